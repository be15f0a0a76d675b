"""Run recordings (MCAP): channel names, a thread-safe writer and a reader that survives damage.

One MCAP file per run (``OUT/recording.mcap``), one channel per source:

``/telemetry``   downlink packets as the onboard sent them (CCSDS, one packet per message)
``/commands``    uplink command packets as sent to the onboard (CCSDS TC, tagged)
``/truth``       bench-only ``sim_truth`` packets (the simulator's truth)
``/bench``       bench-only ``scenario_progress`` / ``scenario_verdict`` / ``scenario_criterion`` packets
``/raw/<port>/from_device``, ``/raw/<port>/to_device``   raw device traffic per port (lrf, can, amu)

A writer may add channels of its own (``extra_topics``: rover-gse's session archive keeps its event log
on ``/gse/events``). A message's log time is the recorder's wall clock (ns), in capture order; the
packets carry the onboard device time themselves. Metadata records: ``run`` (scenario, mode) and
``onboard_config`` (the onboard TOML of the run, ``text``), which ``rover-onboard --replay`` uses.
``read_recording`` reads a file front to back and stops at the first damage (truncation, bad CRC,
garbage), returning what came before and saying where it stopped; it never raises for a damaged file.

A full disk does not corrupt a recording: the writer writes through its own unbuffered file, knows where
its last complete record ends, and on a write that fails for want of room (``estimator.errors.
is_disk_full``) cuts the file back there, ends it with a footer (no summary section) when that fits, and
stops recording (``failure`` says why, ``dropped`` counts what it no longer wrote). The file then reads
(with this reader and with mcap's own) up to its last complete chunk.
"""

from __future__ import annotations

import os
import struct
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from estimator.errors import ConfigError, DiskFullError, is_disk_full

TELEMETRY = "/telemetry"
COMMANDS = "/commands"
TRUTH = "/truth"
BENCH = "/bench"
PACKET_TOPICS = (TELEMETRY, COMMANDS, TRUTH, BENCH)
"""Channels whose messages are CCSDS space packets (decode with estimator.protocols.telemetry)."""
RAW_PORTS = ("lrf", "can", "amu")
"""Device ports whose raw traffic is recorded (amu: the attitude sensor's text output, when used)."""
DIRECTIONS = ("from_device", "to_device")
PACKET_ENCODING = "ccsds-space-packet"
RAW_ENCODING = "octet-stream"
PACKET_SCHEMA = "rover.telemetry"
"""Schema name of the packet channels; its data is docs/telemetry.md (the interface document)."""
CHUNK_BYTES = 32 * 1024
"""Small chunks: a damaged file loses at most about this much before the damage."""


def raw_topic(port: str, direction: str) -> str:
    """Channel name of one port's traffic in one direction; ConfigError for an unknown one."""
    if port not in RAW_PORTS or direction not in DIRECTIONS:
        raise ConfigError(f"raw channel {port!r}/{direction!r}: allowed ports {', '.join(RAW_PORTS)}, "
                          f"directions {', '.join(DIRECTIONS)}")
    return f"/raw/{port}/{direction}"


RAW_TOPICS = tuple(raw_topic(p, d) for p in RAW_PORTS for d in DIRECTIONS)
TOPICS = (*PACKET_TOPICS, *RAW_TOPICS)
"""Every channel of a recording."""


MCAP_MAGIC = b"\x89MCAP0\r\n"
END_RECORDS = (struct.pack("<BQI", Opcode.DATA_END, 4, 0) + struct.pack("<BQQQI", Opcode.FOOTER, 20, 0, 0, 0)
               + MCAP_MAGIC)
"""A data end (no CRC) and a footer without a summary section: how a recording cut short still ends."""


class _CommittedFile:
    """An unbuffered file for mcap's writer: every write is whole or raises, and ``tell`` is exact."""

    def __init__(self, path: Path) -> None:
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        self.position = 0

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self.fd, view)
            self.position += n
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self.position

    def flush(self) -> None:
        """Nothing is buffered."""

    def cut(self, size: int) -> None:
        """Truncate the file back to ``size`` bytes and go on writing from there."""
        os.ftruncate(self.fd, size)
        os.lseek(self.fd, size, os.SEEK_SET)
        self.position = size

    def close(self) -> None:
        os.close(self.fd)


class RecordingWriter:
    """Writes one recording; ``add`` may be called from any thread (one lock around the writer)."""

    def __init__(self, path: str | Path, schema_text: str = "",
                 clock_ns: Callable[[], int] | None = None,
                 extra_topics: dict[str, str] | None = None) -> None:
        import time

        self.path = Path(path)
        self._file = _CommittedFile(self.path)
        self._writer = Writer(self._file, chunk_size=CHUNK_BYTES,  # type: ignore[arg-type]  # write and tell suffice
                              compression=CompressionType.ZSTD)
        self._lock = threading.Lock()
        self._clock = clock_ns or time.time_ns
        self.closed = False
        self.failure: DiskFullError | None = None
        """Set when the disk filled: the recording stopped there (cut back to its last complete record)."""
        self.dropped = 0
        """Messages and metadata records not written because the recording had stopped on a full disk."""
        self._good = 0
        """The end of the last complete record in the file (where a failed write is cut back to)."""
        self._guarded(lambda: self._writer.start(profile="", library="rover-bench"))
        schema = self._writer.register_schema(PACKET_SCHEMA, "markdown", schema_text.encode("utf-8"))
        self._channels = {t: self._writer.register_channel(
            t, PACKET_ENCODING if t in PACKET_TOPICS else RAW_ENCODING,
            schema if t in PACKET_TOPICS else 0) for t in TOPICS}
        for topic, encoding in (extra_topics or {}).items():    # a user's own channels (topic: encoding)
            self._channels[topic] = self._writer.register_channel(topic, encoding, 0)
        self._good = self._file.position
        self._seq = dict.fromkeys(self._channels, 0)
        self.counts = dict.fromkeys(self._channels, 0)

    def _guarded(self, write: Callable[[], object]) -> bool:
        """Run one writer call (under the lock); on a full disk, end the file at its last complete record
        and stop. False when nothing was written (stopped, or the disk full now)."""
        if self.failure is not None:
            self.dropped += 1
            return False
        try:
            write()
        except OSError as exc:
            if not is_disk_full(exc):
                raise
            self._stop_at_good(exc)
            return False
        self._good = self._file.position
        return True

    def _stop_at_good(self, exc: OSError) -> None:
        """Cut the file back to its last complete record and end it there with a footer if it fits."""
        self.failure = DiskFullError.of(exc, self.path)
        self._file.cut(self._good)
        if self._good == 0:
            return  # not even the header was written: an empty file
        try:
            self._file.write(END_RECORDS)
        except OSError:
            self._file.cut(self._good)  # no footer: the reader still reads up to here

    def add(self, topic: str, data: bytes, log_time_ns: int | None = None) -> None:
        """Record one message on a channel (ignored once closed, so late threads do no harm)."""
        if topic not in self._channels:
            raise ConfigError(f"recording channel {topic!r}: allowed {', '.join(self._channels)}")
        with self._lock:
            if self.closed:
                return
            t = self._clock() if log_time_ns is None else log_time_ns
            if self._guarded(lambda: self._writer.add_message(
                    self._channels[topic], log_time=t, data=bytes(data), publish_time=t,
                    sequence=self._seq[topic])):
                self._seq[topic] += 1
                self.counts[topic] += 1

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (string keys and values)."""
        with self._lock:
            if not self.closed:
                record = {str(k): str(v) for k, v in values.items()}
                self._guarded(lambda: self._writer.add_metadata(name, record))

    def close(self) -> None:
        """Finish the file (summary, footer) and close it (idempotent); a full disk ends it short instead."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                if self.failure is None:
                    self._guarded(self._writer.finish)
            finally:
                self._file.close()


@dataclass(frozen=True)
class RecordedMessage:
    """One recorded message: channel, log time (ns) and bytes."""

    topic: str
    log_time_ns: int
    data: bytes


@dataclass
class Recording:
    """What could be read of a recording: messages in file order, metadata, and any damage."""

    path: str
    messages: list[RecordedMessage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    damaged: bool = False
    damage: str = ""
    complete: bool = False
    """True when the file's footer was reached (it was closed properly)."""

    def topic(self, name: str) -> list[RecordedMessage]:
        """The messages of one channel, in order."""
        return [m for m in self.messages if m.topic == name]

    def counts(self) -> dict[str, int]:
        """Messages per channel."""
        out: dict[str, int] = {}
        for m in self.messages:
            out[m.topic] = out.get(m.topic, 0) + 1
        return out


def iter_records(path: str | Path) -> Iterator[object]:
    """MCAP records of a file front to back (chunks opened, CRCs checked); raises at damage."""
    with open(path, "rb") as f:
        yield from StreamReader(f, validate_crcs=True, record_size_limit=1 << 28).records


def read_recording(path: str | Path, keep: Callable[[str, bytes], bool] | None = None) -> Recording:
    """Read a recording up to its end or its first damage (then ``damaged`` and ``damage`` say so).

    ``keep(topic, data)``: only the messages it accepts are kept (a long run's recording holds every
    device byte and truth record; a reader of its telemetry need not hold them all).
    """
    rec = Recording(str(path))
    channels: dict[int, str] = {}
    read = 0
    try:
        for record in iter_records(path):
            if isinstance(record, Channel):
                channels[record.id] = record.topic
            elif isinstance(record, Message):
                topic = channels.get(record.channel_id)
                if topic is None:
                    raise McapError(f"message on unknown channel {record.channel_id}")
                read += 1
                if keep is None or keep(topic, record.data):
                    rec.messages.append(RecordedMessage(topic, record.log_time, bytes(record.data)))
            elif isinstance(record, Metadata):
                rec.metadata[record.name] = dict(record.metadata)
            elif isinstance(record, Schema):
                continue
        rec.complete = True
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the recording: {exc}") from exc
    except Exception as exc:  # any decoding failure is damage: keep what came before
        rec.damaged = True
        rec.damage = f"{type(exc).__name__}: {exc} (after {read} messages)"
    return rec
