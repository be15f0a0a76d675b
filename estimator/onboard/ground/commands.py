"""What the ground's commands change on the running onboard: the wheels held, the LRF stream switched.

The app owns one ``WheelHold`` (the plan's drive commands go through it) and one ``ScanSwitch`` (it
starts the stream and says whether lines are used); its ``GroundPort`` methods (hold_wheels,
set_scanning, new_reference: estimator/onboard/ports.py) call these. Each returns '' when done, else
why it does not apply now (the session refuses it as not applicable).
"""

from __future__ import annotations

from estimator.onboard.accounting import LineAccount
from estimator.onboard.config import LrfDeviceConfig
from estimator.onboard.ports import CanDevice, LrfDevice


class WheelHold:
    """The wheels at the plan's speed, unless the ground holds them stopped (stop_wheels until resume)."""

    def __init__(self, can: CanDevice) -> None:
        self.can = can
        self.held = False
        self.plan_speed_m_s = 0.0
        """The plan's last drive command (the speed a resume restores)."""
        self.resent = 0
        """Drive commands sent again because a wheel stood while commanded (the summary's wheel_retries)."""

    def drive(self, speed_m_s: float) -> None:
        """A drive command of the plan: sent as it is, or as 0 while the wheels are held."""
        self.plan_speed_m_s = speed_m_s
        self.can.command_wheels(0.0 if self.held else speed_m_s)

    @property
    def sent_m_s(self) -> float:
        """The speed the wheels are commanded now (0 while held)."""
        return 0.0 if self.held else self.plan_speed_m_s

    def resend(self) -> None:
        """The wheels' command again (a wheel stood while commanded: a frame lost on the bus)."""
        self.resent += 1
        self.can.command_wheels(self.sent_m_s)

    def hold(self, hold: bool) -> str:
        """Hold the wheels stopped (True) or release them to the plan's speed (False)."""
        if not hold and not self.held:
            return "wheels are not held"
        self.held = hold
        self.can.command_wheels(0.0 if hold else self.plan_speed_m_s)
        return ""


class ScanSwitch:
    """The LRF stream, on from the start; while the ground has it off, no line is used."""

    def __init__(self, lrf: LrfDevice, config: LrfDeviceConfig, gaps: LineAccount) -> None:
        self.lrf = lrf
        self.config = config
        self.gaps = gaps
        self.on = True

    def start(self) -> None:
        """Start the stream of the configured steps."""
        self.lrf.start_stream(self.config.start_step, self.config.end_step, self.config.cluster)

    def set(self, on: bool) -> str:
        """Stop the LRF stream and ignore lines (False), or restart it (True)."""
        if on == self.on:
            return f"scanning is already {'on' if on else 'off'}"
        self.on = on
        if on:
            self.gaps.restart()  # the lines not scanned meanwhile were never sent: not lost
            self.start()
        else:
            self.lrf.stop()
        return ""
