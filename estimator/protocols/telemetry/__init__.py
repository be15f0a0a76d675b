"""The telemetry link's interface document and codecs (CCSDS space packets, HMAC-authenticated commands).

``definitions``: the table of packet kinds (apids, fields, types, units, bounds); ``acks``: the
alarm_acks window both ways; ``codec``: telemetry packets <-> bytes (and their tags); ``gate``: a
receiver's checks of tag, bounds and replay; ``commands``: commands <-> bytes and the onboard's
CommandGate; ``keys``: the key file's format and checks and the key ring (``load_key``, every
program's one loader); ``document``: the markdown of docs/telemetry.md generated from the table.
The names below are the public API.
"""

from estimator.protocols.telemetry.acks import ack_fields, acked_ids
from estimator.protocols.telemetry.codec import (
    Packet,
    SequenceCounter,
    decode_datagram,
    decode_packet,
    definition,
    encode,
    encode_packet,
    split_packets,
    telemetry_tag,
)
from estimator.protocols.telemetry.commands import (
    MAX_CMD_SEQ,
    SEQUENCE_WINDOW,
    Command,
    CommandGate,
    decode_command,
    encode_command,
    parse_key,
    peek_command,
    peek_key_id,
)
from estimator.protocols.telemetry.definitions import (
    ACK_WINDOW,
    ALARM_IDS,
    ALL_ALARMS,
    BENCH_ONLY,
    BY_APID,
    LEVEL_THRESHOLDS,
    LEVELS,
    MISSING_I16,
    PACKETS,
    PHASES,
    PROFILE_POINTS,
    REJECT_REASONS,
    SCENARIO_STATES,
    TILE_CELLS,
    Field,
    PacketDef,
)
from estimator.protocols.telemetry.gate import TelemetryGate
from estimator.protocols.telemetry.keys import CommandKey, KeyRing, load_key, load_key_file, read_keys

__all__ = [
    "ACK_WINDOW",
    "ALARM_IDS",
    "ALL_ALARMS",
    "BENCH_ONLY",
    "BY_APID",
    "LEVELS",
    "LEVEL_THRESHOLDS",
    "MAX_CMD_SEQ",
    "MISSING_I16",
    "PACKETS",
    "PHASES",
    "PROFILE_POINTS",
    "REJECT_REASONS",
    "SCENARIO_STATES",
    "SEQUENCE_WINDOW",
    "TILE_CELLS",
    "Command",
    "CommandGate",
    "CommandKey",
    "Field",
    "KeyRing",
    "Packet",
    "PacketDef",
    "SequenceCounter",
    "TelemetryGate",
    "ack_fields",
    "acked_ids",
    "decode_command",
    "decode_datagram",
    "decode_packet",
    "definition",
    "encode",
    "encode_command",
    "encode_packet",
    "load_key",
    "load_key_file",
    "parse_key",
    "peek_command",
    "peek_key_id",
    "read_keys",
    "split_packets",
    "telemetry_tag",
]
