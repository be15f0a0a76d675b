"""The telemetry link's interface document and codecs (CCSDS space packets, HMAC-authenticated commands).

``definitions``: the table of packet kinds (apids, fields, types, units, bounds); ``codec``: telemetry
packets <-> bytes (and their tags); ``gate``: a receiver's checks of tag, bounds and replay;
``commands``: commands <-> bytes and the onboard's CommandGate; ``document``: the markdown
of docs/telemetry.md generated from the table. The names below are the public API.
"""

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
    Command,
    CommandGate,
    decode_command,
    encode_command,
    parse_key,
    peek_command,
)
from estimator.protocols.telemetry.definitions import (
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

__all__ = [
    "ALL_ALARMS",
    "BENCH_ONLY",
    "BY_APID",
    "LEVELS",
    "LEVEL_THRESHOLDS",
    "MISSING_I16",
    "PACKETS",
    "PHASES",
    "PROFILE_POINTS",
    "REJECT_REASONS",
    "SCENARIO_STATES",
    "TILE_CELLS",
    "Command",
    "CommandGate",
    "Field",
    "Packet",
    "PacketDef",
    "SequenceCounter",
    "TelemetryGate",
    "decode_command",
    "decode_datagram",
    "decode_packet",
    "definition",
    "encode",
    "encode_command",
    "encode_packet",
    "parse_key",
    "peek_command",
    "split_packets",
    "telemetry_tag",
]
