"""A CAN bus with its real devices (motor drivers, AMU, SLCAN adapter) on scripted backends (fault tests)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from estimator.protocols.amu import AmuAngles, decode_amu
from estimator.protocols.motors import TiltStatus, WheelStatus, decode_motor
from estimator.protocols.samples import AttitudeSample
from estimator.protocols.slcan import CanFrame, decode_frame
from firmware_sim.backends import IdealTilt, IdealWheels, ManualClock
from firmware_sim.can.amu import AmuDevice
from firmware_sim.can.bus import CanBus
from firmware_sim.can.motors import MotorSet, attach_motors
from firmware_sim.can.slcan_adapter import SlcanAdapter
from firmware_sim.fault_plan import FaultEvent, FaultPlan

AMU_START = CanFrame(0x050, b"\x01\x01")


class SwayingAmu:
    """AMU backend whose roll and pitch change with time (so a stuck or biased value shows)."""

    def __init__(self, clock: ManualClock) -> None:
        self.clock = clock

    def now_s(self) -> float:
        """Simulated time."""
        return self.clock()

    def attitude_at(self, t_s: float) -> AttitudeSample:
        """Roll 2 deg * sin(t), pitch 1 deg * cos(t), a small roll rate."""
        return AttitudeSample(t_s, math.radians(2.0 * math.sin(t_s)), math.radians(math.cos(t_s)), 0.1,
                              roll_rate=0.05)


class Recorder:
    """A bus node that keeps every frame with its bus time (a CAN analyser on the bus)."""

    def __init__(self, bus: CanBus) -> None:
        self.frames: list[tuple[CanFrame, float]] = []
        bus.attach(self)

    def on_frame(self, frame: CanFrame, now_s: float) -> None:
        self.frames.append((frame, now_s))

    def tick(self, now_s: float) -> None:
        pass


@dataclass
class HostWire:
    """What the adapter wrote to the host; ``accept`` False makes the host's side full (frames lost)."""

    lines: list[bytes] = field(default_factory=list)
    accept: bool = True

    def write(self, data: bytes) -> bool:
        if data.startswith((b"t", b"T")) and not self.accept:
            return False
        self.lines.append(data)
        return True

    def frames(self) -> list[CanFrame]:
        """The frames the host received (timestamps stripped)."""
        return [decode_frame(line[:-1]) for line in self.lines if line[:1] == b"t"]

    def replies(self) -> list[bytes]:
        """Everything but frames (CR, BEL, z, F..., V...)."""
        return [line for line in self.lines if line[:1] != b"t"]


class CanRig:
    """The bus, its devices and a host on the adapter (channel open at 1 Mbit/s), on a manual clock."""

    def __init__(self, faults: Sequence[FaultEvent] = (), seed: int = 0, tilt_deg: float = 60.0,
                 timestamps: bool = False, armed: bool = True) -> None:
        self.clock = ManualClock(0.0)
        self.plan = FaultPlan(list(faults), seed=seed)
        if armed:
            self.plan.arm(0.0)
        self.bus = CanBus(fault_plan=self.plan)
        self.adapter = SlcanAdapter(self.bus)
        self.tilt = IdealTilt(self.clock, angle_deg=tilt_deg)
        self.wheels = IdealWheels(self.clock, counts_per_m=10000.0)
        self.motors: MotorSet = attach_motors(self.bus, self.tilt, self.wheels)
        self.amu = AmuDevice(self.bus, SwayingAmu(self.clock))
        self.recorder = Recorder(self.bus)
        self.host = HostWire()
        self.adapter.connect(self.host.write)
        self.adapter.feed(b"S8\r" + (b"Z1\r" if timestamps else b"") + b"O\r")

    def host_sends(self, frame: CanFrame) -> None:
        """The host writes one frame line to the adapter."""
        data = frame.data.hex().upper().encode()
        self.adapter.feed(b"t%03X%d" % (frame.arbitration_id, len(frame.data)) + data + b"\r")

    def flags(self) -> int:
        """The host reads the status flags (``F``)."""
        before = len(self.host.lines)
        self.adapter.feed(b"F\r")
        reply = self.host.lines[before:][-1]
        return int(reply[1:3], 16)

    def run_to(self, t_s: float, step_s: float = 0.005) -> None:
        """Tick the bus (plan first, as DeviceSet does) in steps up to t_s."""
        while self.clock() < t_s - 1e-9:
            now = self.clock.t_s = round(min(self.clock() + step_s, t_s), 9)
            self.plan.tick(now)
            self.bus.tick(now)

    def start_amu(self) -> None:
        """The host starts the AMU through the adapter."""
        self.host_sends(AMU_START)

    def bus_frames(self, ident: int) -> list[tuple[CanFrame, float]]:
        """Frames of one identifier the bus carried, with their bus times."""
        return [(f, t) for f, t in self.recorder.frames if f.arbitration_id == ident]


def angles(frame: CanFrame) -> AmuAngles:
    """The AMU angle frame's values."""
    message = decode_amu(frame)
    assert isinstance(message, AmuAngles)
    return message


def tilt_statuses(frames: list[CanFrame]) -> list[TiltStatus]:
    """The tilt statuses among frames."""
    return [m for f in frames if f.arbitration_id == 0x101 and isinstance(m := decode_motor(f), TiltStatus)]


def wheel_statuses(frames: list[CanFrame], wheel: int) -> list[WheelStatus]:
    """One wheel's statuses among frames."""
    return [m for f in frames if f.arbitration_id == 0x120 + wheel
            and isinstance(m := decode_motor(f), WheelStatus)]


def binomial_bounds(n: int, p: float, z: float = 4.0) -> tuple[float, float]:
    """Counts within z standard deviations of n * p."""
    sd = math.sqrt(n * p * (1 - p))
    return n * p - z * sd, n * p + z * sd
