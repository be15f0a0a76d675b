"""docs/telemetry.md from the definitions table: ``python -m estimator.protocols.telemetry.document``."""

from __future__ import annotations

import sys

from estimator.protocols.telemetry.codec import TM_KEY_LABEL
from estimator.protocols.telemetry.commands import SEQUENCE_WINDOW
from estimator.protocols.telemetry.definitions import (
    ALL_ALARMS,
    DEVICE_TIME_LIMIT_S,
    PACKETS,
    PRIMARY_HEADER_BYTES,
    REPLAY_WINDOW_S,
    SECONDARY_HEADER_BYTES,
    TAG_BYTES,
    TILE_CELLS,
    TILE_INDEX_LIMIT,
    Field,
    PacketDef,
)

_TYPE_TEXT = {"u8": "uint8", "u16": "uint16", "u32": "uint32", "i16": "int16", "i32": "int32", "i64": "int64",
              "f32": "float32 (IEEE 754)", "f64": "float64 (IEEE 754)"}
_SECONDARY = ("TM: `t_us`, int64, onboard device time in microseconds; "
              "TC: `cmd_seq` uint32 (the command sequence number), `key_id` uint16 (the id of "
              "the key that tagged it), then 2 zero bytes")
_TAG = "HMAC-SHA256 (key shared by the rover and the ground) over every byte before it"
_TILES, _SPAN = f"{-TILE_INDEX_LIMIT}..{TILE_INDEX_LIMIT - 1}", 2 * TILE_INDEX_LIMIT
_SEC_END = PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES - 1
_INTRO = f"""# Telemetry and commands: the interface document

Generated from `estimator/protocols/telemetry/definitions.py` by
`python -m estimator.protocols.telemetry.document > docs/telemetry.md` (a test checks that the two
agree). Every packet is one CCSDS space packet (CCSDS 133.0-B-2) in one UDP datagram; all numbers
are big-endian, no padding. Byte offsets below count from the first byte of the packet.

## Layout common to every packet

| bytes | field | content |
|---|---|---|
| 0-1 | packet id | version 0 (3 bits), type (1 bit: TM 0, TC 1), secondary header flag 1, apid (11 bits) |
| 2-3 | sequence control | sequence flags 0b11 (unsegmented), sequence count (14 bits, per apid, wraps) |
| 4-5 | data length | bytes after the primary header minus one |
| {PRIMARY_HEADER_BYTES}-{_SEC_END} | secondary header | {_SECONDARY} |
| {PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES}- | user data | the kind's fields below |
| last {TAG_BYTES} (TC; TM when authenticated) | tag | {_TAG} |

Telemetry (downlink) goes from the onboard program (and, for bench-only kinds, from the bench) to
the ground tool over UDP (default 127.0.0.1:10950). Commands (uplink) go to the onboard program's
command port (default 127.0.0.1:10951); it executes a command only if its `key_id` is one of its
keys, the tag is valid with that key and `cmd_seq` is above the last sequence number accepted with
that key and at most {SEQUENCE_WINDOW} ahead of it, and answers every command with a `command_reply`
packet (see docs/link.md for the window kept across restarts).
Bench-only kinds (apids 0x180-0x1BF) carry the simulator's truth and the
scenario's progress: a ground tool must keep them apart from the rover's data. A field `strN` is N
bytes of ASCII, NUL-padded; `-32768` in an int16 height/point field means "no value"; NaN in a
float field means "no estimate". `ack_alarm.alarm_id = {ALL_ALARMS}` acknowledges every alarm.

## Bounds and authenticated telemetry

Every packet kind has one fixed length (two for telemetry: untagged, or {TAG_BYTES} bytes longer when
tagged), so no field sizes memory by its value but these, which a receiver checks: a field's range
is in its meaning below ("range lo..hi", both ends included; NaN passes a float field), and every
packet's device time lies within +-{DEVICE_TIME_LIMIT_S:g} s. A packet outside is refused and counted
(`out_of_bounds`), never shown. `tile_ix` and `tile_iy` lie in {_TILES}: a terrain map holds at most
{_SPAN} x {_SPAN} tiles of {TILE_CELLS} x {TILE_CELLS} cells.

Telemetry is authenticated wherever a command key is configured (the onboard's `[telemetry]
key_file`/`key_env`, on by default; every `rover-bench run` has one): each packet then ends with a
{TAG_BYTES}-byte tag, HMAC-SHA256 over every byte before it with the telemetry key
HMAC-SHA256(command key, `{TM_KEY_LABEL.decode()}`) (one key file; a telemetry tag is never a
command tag). A receiver that has the key refuses and counts a packet without a tag (`no_tag`), with
a wrong one (`bad_tag`), one more than {REPLAY_WINDOW_S:g} s of device time behind the newest
authenticated packet of its origin, rover or bench (`replayed`; after the link has been silent for
the receiver's stale time a new time base is taken: a restarted rover), and every datagram from a
host other than the rover's. Without a key the tag is skipped unchecked.
"""


def _choices(f: Field) -> str:
    bounds = "" if f.bounds is None else f" (range {f.bounds[0]:g}..{f.bounds[1]:g})"
    return bounds + ("" if not f.choices else " (" + ", ".join(f"{k} {v}" for k, v in f.choices.items())
                     + ")")


def section(d: PacketDef) -> str:
    """The markdown section of one packet kind."""
    kind = "command (TC)" if d.kind == "tc" else "telemetry (TM)"
    bench = " **bench only**" if d.bench_only else ""
    lines = [f"### `{d.name}` apid 0x{d.apid:03X} ({d.apid}), {kind}{bench}", "", d.doc, "",
             f"Packet length {d.packet_bytes} bytes{'; ' + d.rate if d.rate else ''}.", ""]
    if not d.fields:
        return "\n".join([*lines, "No fields.", ""])
    lines += ["| offset | field | type | count | unit | meaning |", "|---|---|---|---|---|---|"]
    offset = PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES
    for f in d.fields:
        type_text = f"{f.type} (ASCII)" if f.type.startswith("str") else _TYPE_TEXT[f.type]
        lines.append(f"| {offset} | `{f.name}` | {type_text} | {f.count} | {f.unit or '-'} | "
                     f"{f.doc}{_choices(f)} |")
        offset += f.size
    return "\n".join([*lines, ""])


def _recordings() -> str:
    from estimator.protocols import recording as rc

    rows = [f"| `{t}` | {rc.PACKET_ENCODING} | {what} |" for t, what in (
        (rc.TELEMETRY, "downlink packets as the onboard sent them"),
        (rc.COMMANDS, "command packets as sent up"), (rc.TRUTH, "bench-only sim_truth packets"),
        (rc.BENCH, "bench-only scenario progress, verdict and criteria"))]
    rows += [f"| `{t}` | {rc.RAW_ENCODING} | bytes that crossed the emulator's port |" for t in rc.RAW_TOPICS]
    return "\n".join([
        "## Recordings", "", "`rover-bench run` writes `OUT/recording.mcap` (MCAP): one message per packet "
        "or raw chunk, log time the recorder's wall clock (ns) in capture order. The packet channels' "
        f"schema `{rc.PACKET_SCHEMA}` holds this document. Metadata `onboard_config` (`text`: the "
        "onboard TOML of the run) and `run` (scenario, mode, seed).", "",
        "| channel | message encoding | content |", "|---|---|---|", *rows, ""])


def markdown() -> str:
    """The whole interface document."""
    tm = [d for d in PACKETS.values() if d.kind == "tm" and not d.bench_only]
    bench = [d for d in PACKETS.values() if d.bench_only]
    tc = [d for d in PACKETS.values() if d.kind == "tc"]
    parts = [_INTRO, "## Telemetry from the rover", "", *map(section, tm),
             "## Bench-only telemetry", "", *map(section, bench), "## Commands", "", *map(section, tc),
             _recordings()]
    return "\n".join(parts).rstrip() + "\n"


if __name__ == "__main__":
    sys.stdout.write(markdown())
