"""Opening a recording for replay (plain Python): refuse a file that holds nothing to show, naming why.

A file that is missing, empty, not MCAP at all, of another MCAP format version, damaged before its
first packet, without any of the played channels, or whose packets none decode with this tool's
telemetry document is refused with a ``ConfigError`` that says which and what is allowed; the tool
never opens an empty view over it. A recording damaged after some packets still plays up to the
damage, and ``describe_damage`` says whether it was cut short or corrupted inside.
"""

from __future__ import annotations

from pathlib import Path

from estimator.errors import ConfigError, PacketError
from estimator.protocols.recording import Recording, read_recording
from estimator.protocols.telemetry import decode_packet, split_packets

MCAP_MAGIC = b"\x89MCAP0\r\n"
"""The first (and last) 8 bytes of an MCAP file of format version 0, the one this tool reads."""
ALLOWED = ("allowed: an MCAP recording with /telemetry, /truth or /bench packets "
           "(OUT/recording.mcap of rover-bench run)")


def _refuse(path: Path, why: str) -> ConfigError:
    return ConfigError(f"replay file {path}: {why}; {ALLOWED}")


def _check_head(path: Path) -> bytes:
    """The file's first 8 bytes, once it is known to be a readable MCAP file of version 0."""
    if path.is_dir():
        raise _refuse(path, "is a directory")
    if not path.exists():
        raise ConfigError(f"replay file {path}: no such file")
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise ConfigError(f"replay file {path}: cannot be read ({exc.strerror or exc})") from exc
    if not head:
        raise _refuse(path, "is empty (0 bytes)")
    if len(head) < len(MCAP_MAGIC) and MCAP_MAGIC.startswith(head):
        raise _refuse(path, f"is cut short inside the MCAP header ({len(head)} bytes)")
    if not head.startswith(MCAP_MAGIC[:5]):
        raise _refuse(path, f"is not an MCAP file (it starts with {head!r}; MCAP files with {MCAP_MAGIC!r})")
    if head != MCAP_MAGIC:
        version = head[5:6].decode("ascii", "replace")
        raise _refuse(path, f"is MCAP format version {version!r}; this tool reads version '0'")
    return head


def describe_damage(path: str | Path, recording: Recording) -> str:
    """What is wrong with a damaged recording: cut short (no footer) or corrupted inside, and where."""
    p = Path(path)
    try:
        size = p.stat().st_size
        with open(p, "rb") as f:
            f.seek(max(0, size - len(MCAP_MAGIC)))
            tail = f.read()
    except OSError:
        size, tail = -1, b""
    read = f"{len(recording.messages)} messages read before it ({recording.damage})"
    if tail != MCAP_MAGIC or size <= 2 * len(MCAP_MAGIC):
        return (f"truncated: the file ends after {size} bytes without its MCAP footer (the recorder was "
                f"stopped, or the copy is incomplete); {read}")
    return f"corrupted inside the file (its end is intact); {read}"


def _decodes(data: bytes) -> PacketError | None:
    """None when the first packet of a datagram decodes, else why not."""
    try:
        decode_packet(next(split_packets(data), b""))
    except PacketError as exc:
        return exc
    return None


def open_recording(path: str | Path, played_topics: tuple[str, ...]) -> Recording:
    """The recording at ``path``, read up to any damage; ConfigError when it holds nothing to show."""
    p = Path(path)
    _check_head(p)
    rec = read_recording(p)
    played = [m for m in rec.messages if m.topic in played_topics]
    if not played and rec.damaged:
        raise _refuse(p, f"is damaged before its first packet: {describe_damage(p, rec)}")
    if not played:
        found = ", ".join(f"{t} ({n})" for t, n in sorted(rec.counts().items())) or "no channel with messages"
        raise _refuse(p, f"holds no packet to show (its messages: {found})")
    first_error = _decodes(played[0].data)
    if first_error is None or any(_decodes(m.data) is None for m in played[1:]):
        return rec
    raise _refuse(p, f"none of its {len(played)} packets decodes with this tool's telemetry document "
                     f"(a recording of another interface version?); the first: {first_error.reason}: "
                     f"{first_error}")
