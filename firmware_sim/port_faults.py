"""Port-level faults: the LRF's TCP connections reset, a pty unplugged (the LRF's USB port, the SLCAN
adapter), and the links' side of an LRF reboot, driven by the run's fault plan at each tick.

- ``lrf.tcp_reset``: each connected host's TCP connection is reset (RST); the server keeps listening.
- ``lrf.pty_reopen``: the LRF's pty is closed and its link removed for ``duration_s`` (a host's open fd
  is hung up), then a new pty appears under the same name, as a USB device that enumerates again. The
  sensor itself keeps running (its counter, its laser); the stream of the host on that port has ended.
- ``can.unplug``: the same for the SLCAN adapter's pty; the adapter is power-cycled as by USB: its
  channel is closed and its bit rate forgotten, so the host must send ``S`` and ``O`` again.
- ``lrf.reboot`` (the links' side; the sensor's own reboot is firmware_sim/scip/): a UXM drops its TCP
  connections when it reboots and its USB port re-enumerates, so the TCP connections are reset, the
  server does not listen (a connect is refused) and the pty is gone while the sensor boots, then both
  return. The sensor says when (its ``on_reboot`` hook: the power cut and the time it answers again);
  a sensor without that hook is taken to reboot at the fault's onset for ``LRF_BOOT_S``.

What each fault did is counted on the plan: ``connections_reset`` (the connections a reset closed, 0
when none was open), ``pty_closed`` and ``pty_reopened``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from firmware_sim.fault_plan import FaultPlan, ScheduledFault
from firmware_sim.ports import PtyPort, TcpServer

CONSUMER = "ports"
"""The name under which the ports take the one-shot faults' onsets from the plan."""

LRF_BOOT_S = 1.5
"""How long a rebooting LRF is gone from its links when the sensor does not say (an assumption, the
sensor's own default boot time: the UXM-30LX-EW's manual is not public here)."""


class _Plug:
    """One pty that faults may unplug: follows the fault acting now, counts what it did."""

    def __init__(self, plan: FaultPlan, port: PtyPort, on_unplug: Callable[[], None] | None = None) -> None:
        self.plan, self.port, self.on_unplug = plan, port, on_unplug
        self.fault: ScheduledFault | None = None
        """The fault that unplugged the port (None while it is plugged)."""

    def follow(self, fault: ScheduledFault | None) -> None:
        """Unplug the port while a fault acts, plug it back when none does."""
        if fault is not None and self.fault is None:
            self.fault = fault
            self.port.set_plugged(False)
            if self.on_unplug is not None:
                self.on_unplug()
            self.plan.count(fault, "pty_closed")
        elif fault is None and self.fault is not None:
            self.port.set_plugged(True)
            self.plan.count(self.fault, "pty_reopened")
            self.fault = None


class PortFaults:
    """The port-level faults of one device set, applied at each tick of simulated time."""

    def __init__(self, plan: FaultPlan, lrf_tcp: TcpServer | None, lrf_pty: PtyPort | None,
                 can_pty: PtyPort | None, adapter_power_cycle: Callable[[], None] | None = None,
                 sensor: Any = None) -> None:
        self.plan = plan
        self.lrf_tcp = lrf_tcp
        self.lrf_pty = _Plug(plan, lrf_pty) if lrf_pty is not None else None
        self.can_pty = _Plug(plan, can_pty, adapter_power_cycle) if can_pty is not None else None
        self._reboot: ScheduledFault | None = None
        self._boot_end_s = -math.inf
        hook = getattr(sensor, "on_reboot", None)
        self.sensor_says = hook is not None
        """The sensor tells when it reboots and boots (its on_reboot hook); else onsets are taken here."""
        if hook is not None:
            hook.append(self.rebooted)

    def tick(self, now_s: float) -> None:
        """Apply the faults begun, acting or ended at simulated time now_s."""
        plan = self.plan
        for fault in plan.onsets(CONSUMER, "lrf", "tcp_reset", now_s):
            self._reset_tcp(fault)
        if not self.sensor_says:
            for fault in plan.onsets(CONSUMER, "lrf", "reboot", now_s):
                self._booting(fault, fault.begin_s + LRF_BOOT_S)
        self._apply(now_s)

    def rebooted(self, reboot_s: float, ready_s: float) -> None:
        """The sensor's reboot hook: it lost power at reboot_s and answers again at ready_s."""
        due = [f for f in self.plan.onsets(CONSUMER, "lrf", "reboot", reboot_s)
               if abs(f.begin_s - reboot_s) < 1e-6]
        fault = due[-1] if due else self._reboot
        if fault is not None:
            self._booting(fault, ready_s)
            self._apply(reboot_s)

    def _booting(self, fault: ScheduledFault, ready_s: float) -> None:
        if self.lrf_tcp is not None:  # deaf first: a host reconnecting at once must be refused, not taken
            self.lrf_tcp.set_listening(False)
        self._reset_tcp(fault)
        self._reboot, self._boot_end_s = fault, max(self._boot_end_s, ready_s)

    def _apply(self, now_s: float) -> None:
        booting = self._reboot if now_s < self._boot_end_s else None
        if self.lrf_tcp is not None:
            self.lrf_tcp.set_listening(booting is None)
        if self.lrf_pty is not None:
            self.lrf_pty.follow(self.plan.active_at("lrf", "pty_reopen", now_s) or booting)
        if self.can_pty is not None:
            self.can_pty.follow(self.plan.active_at("can", "unplug", now_s))

    def _reset_tcp(self, fault: ScheduledFault) -> None:
        if self.lrf_tcp is not None:
            self.lrf_tcp.reset_clients(lambda n: self.plan.count(fault, "connections_reset", n))
