"""A SCIP sensor with a fault plan on a manual clock, its twin without faults, and what a host reads."""

from __future__ import annotations

from dataclasses import dataclass, field

from estimator.protocols.scip import ScanReply, ScipReply, decode_reply
from firmware_sim.backends import ManualClock, ScriptedLrf, ScriptedLrfConfig
from firmware_sim.fault_plan import FaultEvent, FaultPlan
from firmware_sim.scip.sensor import ScipSensor, ScipSensorConfig
from firmware_sim.scip.session import ScipSession

TICK_S = 0.01
MD_ALL = b"MD0000076000000\n"


@dataclass
class Rig:
    """One sensor on a manual clock; every write kept with the simulated time it was made at."""

    clock: ManualClock
    lrf: ScriptedLrf
    plan: FaultPlan
    sensor: ScipSensor
    session: ScipSession = field(init=False)
    writes: list[tuple[float, bytes]] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.session = self.sensor.connect(lambda data: self.writes.append((self.clock.t_s, data)))

    def send(self, command: bytes) -> None:
        """A command line from the host now."""
        self.session.feed(command)

    def run_until(self, t_s: float) -> None:
        """Tick the sensor every TICK_S of simulated time up to t_s."""
        while self.clock.t_s < t_s - 1e-9:
            self.sensor.tick(self.clock.advance(TICK_S))

    def chunks(self, since: int = 0) -> list[bytes]:
        """What was written, one write each."""
        return [data for _, data in self.writes[since:]]

    def effects(self, index: int = 0) -> dict[str, int]:
        """What fault ``index`` of the plan did."""
        return dict(self.plan.faults[index].effects)


def make_rig(events: list[FaultEvent] | None = None, seed: int = 0, noise_mm: float = 7.0,
             **config: object) -> Rig:
    """A noisy scripted LRF behind a sensor whose plan is armed at t = 0."""
    clock = ManualClock(0.0)
    lrf = ScriptedLrf(clock, ScriptedLrfConfig(noise_mm=noise_mm, seed=3))
    plan = FaultPlan(events or [], seed=seed)
    plan.arm(0.0)
    sensor = ScipSensor(lrf, ScipSensorConfig(**config), fault_plan=plan)  # type: ignore[arg-type]
    return Rig(clock, lrf, plan, sensor)


def streamed(rig: Rig, until_s: float, command: bytes = MD_ALL) -> list[bytes]:
    """The writes of an MD sent at t = 0 (its 00P answer left out) up to until_s."""
    rig.send(command)
    first = len(rig.writes)
    rig.run_until(until_s)
    return rig.chunks(first)


def decoded(chunk: bytes) -> ScipReply | ScanReply:
    """One write decoded by the project's codec (ProtocolError if it does not decode)."""
    assert chunk.endswith(b"\n\n"), chunk[-20:]
    return decode_reply(chunk[:-2])


def stamp_of(chunk: bytes) -> int:
    """The timestamp of a scan reply, read off its third line without checking anything."""
    line = chunk.split(b"\n")[2][:4]
    return sum((c - 0x30) << (6 * (3 - i)) for i, c in enumerate(line))
