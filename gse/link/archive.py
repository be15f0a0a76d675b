"""The live session's archive: an MCAP of everything the tool received and sent, and its event log.

Each live session gets a folder of its own (``session-<UTC start>``) under ``$XDG_STATE_HOME/rover-gse/
sessions/`` (else ``~/.local/state/...``) or ``rover-gse --archive DIR``, holding:

``session.mcap``  the project's recording format (``estimator.protocols.recording.RecordingWriter``, the
                  bench recorder's writer): ``/telemetry`` every datagram as it came from the rover's
                  host (before any check, so a refused one is there too), its log time the receive time
                  (UTC ns); ``/commands`` every command packet sent, resends included; ``/gse/events``
                  the event log, one JSON object a message; metadata ``session`` (tool, listen, rover)
``events.jsonl``  the event log as it grows, one JSON object a line
``alarms.csv``, ``commands.csv``, ``events.csv``   written when the tool closes: the alarm history, the
                  command log (send time, reply time and result of every command) and the event log

``rover-gse --replay DIR/session.mcap`` plays it back with its commands and events as they were. A full
disk stops the archive, never the tool: the MCAP writer ends its file at its last complete record (it
reads back to there), the archive says why once (``problem``, the status line, an event, stderr) and the
tool goes on without it. Any other error writing it does the same.
"""

from __future__ import annotations

import os
import sys
import threading
import time
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path

from estimator.errors import ConfigError, DiskFullError, is_disk_full
from estimator.protocols.recording import COMMANDS, TELEMETRY, RecordingWriter
from gse.models.events import Event

EVENTS_TOPIC = "/gse/events"
"""The session archive's channel of the event log (JSON, one event a message)."""
EVENTS_ENCODING = "json"
MCAP_NAME, EVENTS_NAME = "session.mcap", "events.jsonl"


def default_root(environ: Mapping[str, str] | None = None) -> Path:
    """Where session folders go by default: $XDG_STATE_HOME (else ~/.local/state)/rover-gse/sessions."""
    env = os.environ if environ is None else environ
    return Path(env.get("XDG_STATE_HOME") or Path.home() / ".local" / "state") / "rover-gse" / "sessions"


def new_folder(root: Path, now_s: float | None = None) -> Path:
    """A new session folder under root, named by its UTC start (a suffix when one of that second exists)."""
    stamp = datetime.fromtimestamp(time.time() if now_s is None else now_s, tz=UTC).strftime("%Y%m%dT%H%M%SZ")
    try:
        root.mkdir(parents=True, exist_ok=True)
        for n in range(1000):
            folder = root / (f"session-{stamp}" + (f"-{n}" if n else ""))
            try:
                folder.mkdir()
                return folder
            except FileExistsError:
                continue
    except OSError as exc:
        raise ConfigError(f"--archive {root}: cannot make a session folder there ({exc.strerror or exc}); "
                          "give another --archive DIR, or --no-archive") from exc
    raise ConfigError(f"--archive {root}: 1000 session folders of this second exist already")


class SessionArchive:
    """Writes one session's archive; ``received`` may be called from the downlink's reader thread."""

    def __init__(self, root: Path) -> None:
        self.folder = new_folder(Path(root))
        self.path = self.folder / MCAP_NAME
        try:
            self.writer = RecordingWriter(self.path, extra_topics={EVENTS_TOPIC: EVENTS_ENCODING})
            self._events = open(self.folder / EVENTS_NAME, "a", encoding="utf-8")  # noqa: SIM115 (kept open)
        except OSError as exc:
            raise ConfigError(f"--archive: cannot write {self.folder} ({exc.strerror or exc}); give another "
                              "--archive DIR, or --no-archive") from exc
        self.problem = ""
        """Why the archive stopped ('' while it writes): said once, the tool goes on without it."""
        self.reported = False
        self._lock = threading.Lock()
        self.closed = False

    def describe(self, info: Mapping[str, str]) -> None:
        """The archive's ``session`` metadata: the tool and where it listened and commanded."""
        self.writer.metadata("session", {"tool": "rover-gse", "started_utc": self.folder.name[8:], **info})
        self._check_writer()

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per channel."""
        return dict(self.writer.counts)

    def _stop(self, exc: BaseException, what: str) -> None:
        """Stop archiving (once), saying why."""
        with self._lock:
            if self.problem:
                return
            if isinstance(exc, OSError) and is_disk_full(exc) and not isinstance(exc, DiskFullError):
                exc = DiskFullError.of(exc, self.folder)
            self.problem = (f"ARCHIVE STOPPED ({what}): {exc}; the session up to here is in {self.folder}, "
                            "the tool goes on without it")
        print(f"rover-gse: {self.problem}", file=sys.stderr, flush=True)

    def _check_writer(self) -> bool:
        if self.writer.failure is not None:
            self._stop(self.writer.failure, self.path.name)
        return not self.problem

    def received(self, datagram: bytes) -> None:
        """A datagram from the rover's host, now (its receive time)."""
        if self.problem:
            return
        try:
            self.writer.add(TELEMETRY, datagram)
        except Exception as exc:  # never the reader thread's end: the tool goes on without the archive
            self._stop(exc, self.path.name)
            return
        self._check_writer()

    def sent(self, packet: bytes) -> None:
        """A command packet that left (a resend too)."""
        if self.problem:
            return
        try:
            self.writer.add(COMMANDS, packet)
        except Exception as exc:  # any write error stops the archive, not the tool
            self._stop(exc, self.path.name)
            return
        self._check_writer()

    def event(self, event: Event) -> None:
        """One event of the log: on its channel and a line of events.jsonl."""
        if self.problem or self.closed:
            return
        text = event.to_json()
        try:
            self.writer.add(EVENTS_TOPIC, text.encode("utf-8"))
            if self._check_writer():
                self._events.write(text + "\n")
                self._events.flush()
        except Exception as exc:  # any write error stops the archive, not the tool
            self._stop(exc, EVENTS_NAME)

    def close(self, files: Mapping[str, str] | None = None) -> None:
        """Write the closing files (name: text), end the MCAP (idempotent)."""
        if self.closed:
            return
        self.closed = True
        for name, text in (files or {}).items():
            if self.problem:
                break
            try:
                (self.folder / name).write_text(text, encoding="utf-8")
            except OSError as exc:
                self._stop(exc, name)
        try:
            self._events.close()
        except OSError as exc:
            self._stop(exc, EVENTS_NAME)
        try:
            self.writer.close()
        except OSError as exc:
            self._stop(exc, self.path.name)
        self._check_writer()
