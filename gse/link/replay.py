"""Replay of a recording (plain Python): a play clock over the recorded packets, with pause, seek and speed.

The clock runs on the recording's log times (the recorder's capture times, in order). What the
packets show is still plotted against the onboard time they carry. A damaged recording plays up to
the damage (``estimator.protocols.recording.read_recording`` stops there) and says where.
"""

from __future__ import annotations

import bisect
import math
from pathlib import Path

from estimator.errors import ConfigError
from estimator.protocols.recording import BENCH, COMMANDS, TELEMETRY, TRUTH, Recording
from gse.link.archive import EVENTS_TOPIC
from gse.link.replay_file import describe_damage, open_recording

PLAYED_TOPICS = (TELEMETRY, TRUTH, BENCH)
"""Channels fed to the displays (the commands are counted, not decoded as telemetry)."""
SPEEDS = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0, 16.0)


class Player:
    """Which recorded packets are due at the play clock; the clock moves only while playing."""

    def __init__(self, recording: Recording) -> None:
        self.recording = recording
        msgs = [m for m in recording.messages if m.topic in PLAYED_TOPICS]
        self.commands = sum(1 for m in recording.messages if m.topic == COMMANDS)
        self._t0 = msgs[0].log_time_ns if msgs else 0
        self.times_s = [(m.log_time_ns - self._t0) / 1e9 for m in msgs]
        self.data = [m.data for m in msgs]
        self.pos = 0
        self.clock_s = 0.0
        self.speed = 1.0
        self.paused = False
        events = [m for m in recording.messages if m.topic == EVENTS_TOPIC]
        self.event_times_s = [(m.log_time_ns - self._t0) / 1e9 for m in events]
        self.event_data = [m.data for m in events]
        """A session archive's event log (rover-gse live's own recording), delivered by ``events_due``."""
        self.event_pos = 0

    @classmethod
    def open(cls, path: str | Path) -> Player:
        """A player over a recording file (ConfigError, naming why, if it holds nothing to show)."""
        return cls(open_recording(path, PLAYED_TOPICS))

    @property
    def duration_s(self) -> float:
        """Play time of the last packet (or of a session archive's last event, when later)."""
        last_event = self.event_times_s[-1] if self.event_times_s else 0.0
        return max(self.times_s[-1] if self.times_s else 0.0, last_event)

    @property
    def finished(self) -> bool:
        """True when every packet (and recorded event) was delivered."""
        return self.pos >= len(self.data) and self.event_pos >= len(self.event_data)

    @property
    def damaged(self) -> bool:
        """True when the file was damaged (it plays only up to the damage)."""
        return self.recording.damaged

    @property
    def damage(self) -> str:
        """What is wrong with a damaged recording (cut short or corrupted, and where); '' if whole."""
        return describe_damage(self.recording.path, self.recording) if self.recording.damaged else ""

    def set_speed(self, speed: float) -> None:
        """Play speed (x recorded time)."""
        if not (math.isfinite(speed) and speed > 0):
            raise ConfigError(f"replay speed {speed!r}: allowed a number > 0, e.g. {SPEEDS}")
        self.speed = float(speed)

    def advance(self, wall_dt_s: float) -> list[bytes]:
        """Move the clock by wall_dt_s x speed (unless paused); the packets now due."""
        if not self.paused:
            self.clock_s = min(self.clock_s + max(0.0, wall_dt_s) * self.speed, self.duration_s)
        end = bisect.bisect_right(self.times_s, self.clock_s)
        out, self.pos = self.data[self.pos:end], max(self.pos, end)
        return out

    def rest(self) -> list[bytes]:
        """Every packet not yet delivered (the clock jumps to the end)."""
        out, self.pos = self.data[self.pos:], len(self.data)
        self.clock_s = max(self.clock_s, self.duration_s)
        return out

    def events_due(self) -> list[bytes]:
        """The recorded events up to the play clock not yet delivered (after a seek: from the start)."""
        end = bisect.bisect_right(self.event_times_s, self.clock_s)
        out, self.event_pos = self.event_data[self.event_pos:end], max(self.event_pos, end)
        return out

    def seek(self, t_s: float) -> list[bytes]:
        """Move the clock to t_s; returns every packet up to it (fed from the start into cleared models)."""
        self.clock_s = min(max(0.0, t_s), self.duration_s)
        self.pos = bisect.bisect_right(self.times_s, self.clock_s)
        self.event_pos = 0
        return self.data[:self.pos]
