"""An in-process CAN bus: every frame sent by one node reaches every other node, in device-time order.

Periodic nodes (the motor drivers, the AMU) are ``ScheduledNode``s: at each tick the bus asks each for
its next cycle's device time and lets the earliest go first (ties in the order the nodes were attached),
until every cycle due by the tick has gone. A late tick thus gives every cycle it passed, each at its own
time, in time order across the devices; nothing is re-timed to the tick.

The bus's scheduled faults (``can.drop``, ``can.duplicate``, ``can.delay``; firmware_sim/fault_plan.py)
act on each frame at its bus time: a dropped frame reaches no node, a duplicated one every node twice, a
delayed one every node ``delay_s`` later, after the frames the bus carried up to then. The rate draw of a
frame depends on the plan's seed, the fault and the frame (its device time and identifier) only.
"""

from __future__ import annotations

import heapq
import itertools
import threading
from typing import Protocol, runtime_checkable

from estimator.protocols.slcan import CanFrame
from firmware_sim.fault_plan import FaultPlan

_EPS_S = 1e-9


class CanNode(Protocol):
    """A device on the bus."""

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A frame another node sent."""

    def tick(self, now_s: float) -> None:
        """Simulated time advanced to now_s."""


@runtime_checkable
class ScheduledNode(Protocol):
    """A node with periodic output: the bus sends its cycles in device-time order with the others'."""

    def next_due_s(self) -> float | None:
        """Device time of its next cycle (None: nothing scheduled)."""

    def emit(self, t_s: float, now_s: float) -> None:
        """Send the cycle of device time t_s (the bus is at now_s >= t_s) and pass it."""


BUS_BITRATE = 1_000_000
"""The rover's CAN bit rate (AMU.md: the AMU-3002A Lite's bus runs at 1 Mbit/s)."""


def frame_key(frame: CanFrame, t_s: float) -> int:
    """The item of a frame's rate draw: its device time (µs) and its identifier."""
    return round(t_s * 1_000_000) * (1 << 29) + frame.arbitration_id


class CanBus:
    """Broadcast bus of classic CAN frames at one bit rate, delivered in order under one lock."""

    def __init__(self, bitrate: int = BUS_BITRATE, fault_plan: FaultPlan | None = None) -> None:
        self.bitrate = bitrate
        self.fault_plan = fault_plan if fault_plan is not None else FaultPlan()
        """The run's scheduled faults: the bus's own, and the default plan of the nodes on it."""
        self.nodes: list[CanNode] = []
        self.lock = threading.RLock()
        self.frames_carried = 0
        self._held: list[tuple[float, int, CanFrame, CanNode | None]] = []
        self._seq = itertools.count()

    def attach(self, node: CanNode) -> CanNode:
        """Put a node on the bus; returns it."""
        with self.lock:
            self.nodes.append(node)
        return node

    def send(self, frame: CanFrame, now_s: float, sender: CanNode | None = None) -> None:
        """Put a frame on the bus at device time now_s: to every node but its sender (faults permitting)."""
        with self.lock:
            self._release_before(now_s)
            plan = self.fault_plan
            if plan:
                for fault in plan.active("can", ("drop", "delay"), now_s):
                    if plan.hit(fault, frame_key(frame, now_s)):
                        if fault.event.kind == "drop":
                            plan.count(fault, "frames_dropped")
                            return
                        plan.count(fault, "frames_delayed")
                        release_s = round(now_s + float(fault.event.delay_s or 0.0), 9)
                        heapq.heappush(self._held, (release_s, next(self._seq), frame, sender))
                        return
                copies = 1
                for fault in plan.active("can", ("duplicate",), now_s):
                    if plan.hit(fault, frame_key(frame, now_s)):
                        plan.count(fault, "frames_duplicated")
                        copies = 2
                for _ in range(copies):
                    self._deliver(frame, now_s, sender)
                return
            self._deliver(frame, now_s, sender)

    def _deliver(self, frame: CanFrame, t_s: float, sender: CanNode | None) -> None:
        self.frames_carried += 1
        for node in self.nodes:
            if node is not sender:
                node.on_frame(frame, t_s)

    def release(self, now_s: float) -> None:
        """Deliver the delayed frames whose time has come by now_s, each at its own release time."""
        with self.lock:
            while self._held and self._held[0][0] <= now_s + _EPS_S:
                release_s, _, frame, sender = heapq.heappop(self._held)
                self._deliver(frame, release_s, sender)

    def _release_before(self, t_s: float) -> None:
        """Deliver the delayed frames due before t_s (a frame of t_s goes first, the delayed one after it)."""
        while self._held and self._held[0][0] < t_s - _EPS_S:
            release_s, _, frame, sender = heapq.heappop(self._held)
            self._deliver(frame, release_s, sender)

    @property
    def frames_held(self) -> int:
        """Delayed frames not delivered yet."""
        return len(self._held)

    def tick(self, now_s: float) -> None:
        """Advance every node to now_s, then send every periodic cycle due by now_s in device-time order."""
        with self.lock:
            nodes = list(self.nodes)
            for node in nodes:
                node.tick(now_s)
            due: list[tuple[float, int, ScheduledNode]] = []
            for order, node in enumerate(nodes):
                if isinstance(node, ScheduledNode):
                    t = node.next_due_s()
                    if t is not None and t <= now_s + _EPS_S:
                        due.append((t, order, node))
            heapq.heapify(due)
            while due:
                t, order, scheduled = heapq.heappop(due)
                self._release_before(t)
                scheduled.emit(t, now_s)
                nxt = scheduled.next_due_s()
                if nxt is not None and t < nxt <= now_s + _EPS_S:
                    heapq.heappush(due, (nxt, order, scheduled))
            self.release(now_s)
