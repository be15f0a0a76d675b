"""The HIL world waits for the onboard where its reply fixes what happens next (virtual time).

A motor driver applies a command at its control tick after the latest status it sent
(firmware_sim/can/motors.py), so a command answering status k acts at tick k + 1 exactly when it
reaches the driver before that tick. On a host that is slow or loaded the onboard's reply may come
later on the wall clock than the world's next tick: the world would go on with the old command, and
two runs of one seed would part. ``ReplyGate`` is a node on the bench's CAN bus that sees every frame:

- **power-on**: the world stands at t = 0 (no step, no device tick) until the onboard's first tilt
  command reaches the bus, so the plan starts at device time 0 in every run, as in direct mode, on the lines'
  and the AMU's grid, whatever the onboard's start-up took on the wall clock; and until the other
  devices the onboard starts before its plan are on (``ready``: the LRF's stream, which travels on
  its own port and may be served after the CAN command), so line 0 is served in every run;
- **a reply due**: ``predict(status, t_s)`` says how many command frames the onboard sends in answer to
  a tilt status (the bench's copy of the onboard's plan, scenarios/runners/reply_shadow.py); while they
  have not all come the world does not step into the tick after that status.

Each wait ends after ``wait_wall_s`` of wall time at the latest (counted in ``timeouts``); after a timed
out reply the gate stops predicting (its copy of the plan may have parted from the onboard's) and the
run goes on paced as before. Only the world waits: the wall clock, and what the onboard does with it,
run on, so the gate is for runs judged on device time (``rover-bench run``), not a live rig.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from estimator.errors import ProtocolError
from estimator.protocols.motors import TiltCommand, TiltStatus, WheelCommand, decode_motor, encode_motor
from estimator.protocols.slcan import CanFrame

Predict = Callable[[TiltStatus, float], int]
"""(tilt status, its device time) -> the command frames the onboard sends in answer (0: none)."""
STATUS_PERIOD_S = 0.02
"""The motor drivers' status period (firmware_sim/can/motors.py PERIOD_S): a reply acts one period on."""
_TILT_STATUS_ID = encode_motor(TiltStatus(0.0, 0)).arbitration_id
_TILT_COMMAND_ID = encode_motor(TiltCommand(0.0)).arbitration_id
_COMMAND_IDS = frozenset({_TILT_COMMAND_ID,
                          *(encode_motor(WheelCommand(w, 0.0)).arbitration_id for w in range(4))})


class ReplyGate:
    """A CAN node that holds the world at power-on and while a predicted reply has not reached the bus."""

    def __init__(self, predict: Predict | None, wall: Callable[[], float], wait_wall_s: float = 30.0,
                 power_on_wall_s: float = 300.0, ready: Callable[[], bool] | None = None,
                 ready_wall_s: float = 10.0) -> None:
        self.predict = predict
        self.wall = wall
        self.wait_wall_s = float(wait_wall_s)
        self.started = False
        """True once the onboard's first command reached the bus (or the power-on wait ran out)."""
        self._power_on_deadline = wall() + float(power_on_wall_s)
        self.ready = ready
        """Whether the devices the onboard starts before its plan are on (None: nothing to wait for)."""
        self.ready_wall_s = float(ready_wall_s)
        self._ready_deadline: float | None = None
        self._powered_on = False
        self._lock = threading.Lock()
        self._due: tuple[float, int, float] | None = None
        """(device time the world may not step into, frames still to come, wall deadline)."""
        self.waits = 0
        """Replies the world was held for."""
        self.timeouts = 0
        """Waits that ran out of wall time (power-on included)."""
        self.unexpected = 0
        """Command frames that came while no reply was due (a retry, a ground command, the plan's first)."""

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A frame on the bus: a tilt status may make a reply due; a command counts towards it."""
        ident = frame.arbitration_id
        if ident in _COMMAND_IDS:
            self._command(ident == _TILT_COMMAND_ID)
        elif ident == _TILT_STATUS_ID and self.started and self.predict is not None:
            try:
                status = decode_motor(frame)
            except ProtocolError:
                return
            if isinstance(status, TiltStatus):
                frames = self.predict(status, now_s)
                if frames > 0:
                    with self._lock:
                        self._due = (now_s + STATUS_PERIOD_S, frames, self.wall() + self.wait_wall_s)
                        self.waits += 1

    def _command(self, tilt: bool) -> None:
        with self._lock:
            if not self.started:  # the plan's first commands: the wheels stopped, then the tilt's
                self.started = tilt
                return
            if self._due is None:
                self.unexpected += 1
                return
            t_s, frames, deadline = self._due
            self._due = None if frames <= 1 else (t_s, frames - 1, deadline)

    def tick(self, now_s: float) -> None:
        """Nothing to do at a tick (the world asks ``hold_s`` before each step)."""

    def hold_s(self) -> float | None:
        """Device time the world may not step into now (None: no hold); a wait past its deadline ends."""
        now = self.wall()
        if not self._powered_on and self._holds_power_on(now):
            return 0.0
        with self._lock:
            if self._due is None:
                return None
            t_s, _, deadline = self._due
            if now <= deadline:
                return t_s
            self._due, self.predict = None, None
            self.timeouts += 1
            return None

    def _holds_power_on(self, now: float) -> bool:
        """Whether the world still stands at t = 0: before the first tilt command, then until ``ready``
        (each wait bounded by its wall time, a timeout when it runs out)."""
        with self._lock:
            if not self.started:
                if now <= self._power_on_deadline:
                    return True
                self.started = True
                self.timeouts += 1
        if self.ready is not None and not self.ready():  # outside the lock: the device has its own
            with self._lock:
                if self._ready_deadline is None:
                    self._ready_deadline = now + self.ready_wall_s
                if now <= self._ready_deadline:
                    return True
                self.timeouts += 1
        self._powered_on = True
        return False

    def report(self) -> dict[str, int]:
        """The waits, their timeouts and the unexpected commands (the run's metrics)."""
        return {"lockstep_waits": self.waits, "lockstep_timeouts": self.timeouts,
                "lockstep_unexpected_commands": self.unexpected}
