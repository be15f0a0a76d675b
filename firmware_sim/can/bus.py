"""An in-process CAN bus: every frame sent by one node reaches every other node."""

from __future__ import annotations

import threading
from typing import Protocol

from estimator.protocols.slcan import CanFrame


class CanNode(Protocol):
    """A device on the bus."""

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        """A frame another node sent."""

    def tick(self, now_s: float) -> None:
        """Simulated time advanced to now_s (send what is due)."""


BUS_BITRATE = 1_000_000
"""The rover's CAN bit rate (AMU.md: the AMU-3002A Lite's bus runs at 1 Mbit/s)."""


class CanBus:
    """Broadcast bus of classic CAN frames at one bit rate, delivered in order under one lock."""

    def __init__(self, bitrate: int = BUS_BITRATE) -> None:
        self.bitrate = bitrate
        self.nodes: list[CanNode] = []
        self.lock = threading.RLock()
        self.frames_carried = 0

    def attach(self, node: CanNode) -> CanNode:
        """Put a node on the bus; returns it."""
        with self.lock:
            self.nodes.append(node)
        return node

    def send(self, frame: CanFrame, now_s: float, sender: CanNode | None = None) -> None:
        """Deliver a frame to every node but its sender."""
        with self.lock:
            self.frames_carried += 1
            for node in self.nodes:
                if node is not sender:
                    node.on_frame(frame, now_s)

    def tick(self, now_s: float) -> None:
        """Advance every node to now_s."""
        with self.lock:
            for node in list(self.nodes):
                node.tick(now_s)
