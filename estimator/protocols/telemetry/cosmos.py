"""An OpenC3 COSMOS target definition (cmd_tlm) generated from the definitions table:
``python -m estimator.protocols.telemetry.cosmos > docs/cosmos/rover_cmd_tlm.txt``.

Telemetry packets are identified by their apid (APPEND_ID_ITEM); the HMAC tag of a command is a
256-bit BLOCK parameter that the sender must fill (COSMOS does not compute it).
"""

from __future__ import annotations

import sys

from estimator.protocols.telemetry.definitions import PACKETS, TAG_BYTES, Field, PacketDef

TARGET = "ROVER"
_KIND = {"u": "UINT", "i": "INT", "f": "FLOAT"}


def _header(d: PacketDef, item: str) -> list[str]:
    tc = d.kind == "tc"
    return [
        f'  {item} CCSDSVER 3 UINT {"0 0 0 " if tc else ""}"CCSDS packet version"',
        f'  {item} CCSDSTYPE 1 UINT {"1 1 1 " if tc else ""}"CCSDS packet type (TM 0, TC 1)"',
        f'  {item} CCSDSSHF 1 UINT {"1 1 1 " if tc else ""}"CCSDS secondary header flag"',
        f'  {"APPEND_ID_PARAMETER" if tc else "APPEND_ID_ITEM"} CCSDSAPID 11 UINT '
        f'{f"{d.apid} {d.apid} " if tc else ""}{d.apid} "CCSDS application process id"',
        f'  {item} CCSDSSEQFLAGS 2 UINT {"3 3 3 " if tc else ""}"CCSDS sequence flags (3 unsegmented)"',
        f'  {item} CCSDSSEQCNT 14 UINT {"0 16383 0 " if tc else ""}"CCSDS sequence count"',
        f'  {item} CCSDSLENGTH 16 UINT {"0 65535 " + str(d.packet_bytes - 7) + " " if tc else ""}'
        '"CCSDS data length (bytes after the primary header minus one)"',
    ]


def _field(f: Field, tc: bool) -> list[str]:
    name = f.name.upper()
    doc = f.doc.replace('"', "'")
    if f.type.startswith("str"):
        line = (f'  APPEND_PARAMETER {name} {f.size * 8} STRING "" "{doc}"' if tc
                else f'  APPEND_ITEM {name} {f.size * 8} STRING "{doc}"')
    else:
        kind, bits = _KIND[f.type[0]], int(f.type[1:])
        if f.count > 1:
            line = f'  APPEND_ARRAY_ITEM {name} {bits} {kind} {bits * f.count} "{doc}"'
        elif tc:
            lo, hi = (0, 2**bits - 1) if kind == "UINT" else (-(2 ** (bits - 1)), 2 ** (bits - 1) - 1)
            line = f'  APPEND_PARAMETER {name} {bits} {kind} {lo} {hi} 0 "{doc}"'
        else:
            line = f'  APPEND_ITEM {name} {bits} {kind} "{doc}"'
    out = [line]
    if f.unit:
        out.append(f"    UNITS {f.unit} {f.unit}")
    if f.choices:
        out += [f"    STATE {v.upper()} {k}" for k, v in f.choices.items()]
    return out


def packet(d: PacketDef) -> list[str]:
    """COSMOS lines of one packet kind."""
    tc = d.kind == "tc"
    bench = " (bench only)" if d.bench_only else ""
    doc = d.doc.replace('"', "'")
    lines = [f'{"COMMAND" if tc else "TELEMETRY"} {TARGET} {d.name.upper()} BIG_ENDIAN "{doc}{bench}"',
             *_header(d, "APPEND_PARAMETER" if tc else "APPEND_ITEM")]
    if tc:
        lines += ['  APPEND_PARAMETER CMD_SEQ 32 UINT 0 4294967295 0 "sequence number (above the last)"',
                  '  APPEND_PARAMETER SPARE 32 UINT 0 0 0 "zero"']
    else:
        lines += ['  APPEND_ITEM T_US 64 INT "onboard device time"', "    UNITS microseconds us"]
    for f in d.fields:
        lines += _field(f, tc)
    if tc:
        lines.append(f'  APPEND_PARAMETER HMAC {TAG_BYTES * 8} BLOCK "" "HMAC-SHA256 of the bytes before it"')
    return [*lines, ""]


def cmd_tlm() -> str:
    """The whole target definition."""
    lines = [f"# {TARGET} target: generated from estimator/protocols/telemetry/definitions.py", ""]
    for d in PACKETS.values():
        lines += packet(d)
    return "\n".join(lines)


if __name__ == "__main__":
    sys.stdout.write(cmd_tlm())
