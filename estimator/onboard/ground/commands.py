"""What the ground's commands do to the running onboard app (the ground session calls these).

Each returns '' when done, else why it does not apply now (the session refuses it as not applicable).
The app keeps the devices, the controller, the slip stage and the state these change
(``wheels_held``, ``scanning``, the plan's last speed).
"""

from __future__ import annotations


class GroundCommands:
    """The app's side of stop_wheels / resume, set_scanning and new_reference (mixed into OnboardApp)."""

    def hold_wheels(self, hold: bool) -> str:
        """Hold the wheels stopped (True) or release them to the plan's speed (False)."""
        if not hold and not self.wheels_held:
            return "wheels are not held"
        self.wheels_held = hold
        self.can.command_wheels(0.0 if hold else self._plan_speed_m_s)
        return ""

    def set_scanning(self, on: bool) -> str:
        """Stop the LRF stream and ignore lines (False), or restart it (True)."""
        if on == self.scanning:
            return f"scanning is already {'on' if on else 'off'}"
        self.scanning = on
        if on:
            self.gaps.restart()  # the lines not scanned meanwhile were never sent: not lost
            self.lrf.start_stream(self.cfg.lrf.start_step, self.cfg.lrf.end_step, self.cfg.lrf.cluster)
        else:
            self.lrf.stop()
        return ""

    def new_reference(self) -> str:
        """A new standing reference sweep now, and a new reference map for the slip stage."""
        commands = self.controller.new_reference()
        if not commands:
            return f"no new reference in phase {self.controller.phase}"
        if self.slip is not None:
            self.slip.new_reference()
        if self.refiner is not None:
            self.refiner.new_reference()
        self._send(commands)
        return ""
