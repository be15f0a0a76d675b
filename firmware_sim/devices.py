"""DeviceSet: every emulator of a run on its ports, ticked by the bench's clock.

Ports: the LRF on TCP and a pty, the SLCAN adapter (AMU and motor drivers on its CAN bus) on a pty,
and the AMU's serial text output on a pty of its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from estimator.validation import Validated, choice, flag, instance, integer
from firmware_sim.amu_text import TEXT_BAUD, AmuTextDevice
from firmware_sim.backends import AmuBackend, LrfBackend, TiltBackend, WheelBackend
from firmware_sim.can.amu import AmuDevice
from firmware_sim.can.bus import CanBus
from firmware_sim.can.motors import attach_motors
from firmware_sim.can.slcan_adapter import SlcanAdapter
from firmware_sim.fault_plan import FaultPlan
from firmware_sim.faults import CanFaults, ScipFaults
from firmware_sim.port_faults import PortFaults
from firmware_sim.port_io import SessionFactory
from firmware_sim.ports import PtyPort, TcpServer
from firmware_sim.scip.sensor import ScipSensor, ScipSensorConfig
from firmware_sim.serial_line import SerialLine, SerialLineConfig

ADAPTER_FIFO_BYTES = 2048
"""The SLCAN adapter's receive FIFO while no host has its port open: about 90 frame lines (a real
adapter holds a few dozen frames), so a host that left the channel open and comes back gets a FIFO
of old frames, not the seconds it missed. A host that has the port open gets the port's full buffer."""

LRF_PTY_ABSENT_BYTES = 1 << 16
"""What the LRF's pty (the USB stand-in) holds while no host has it open: about 27 full scans, so a
host that left a stream running and comes back gets a buffer of old scans, not every scan it missed."""


LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
"""Where the emulators may listen: this machine only."""


@dataclass(frozen=True)
class DeviceSetConfig(Validated):
    """Ports and device settings of one run."""

    host: str = choice("127.0.0.1", LOOPBACK_HOSTS, doc="loopback only")
    lrf_tcp_port: int = integer(10940, 0, 65535, doc="TCP port of the LRF (0: any free one)")
    lrf_pty: bool = flag(True)
    lrf_line: SerialLineConfig = instance(SerialLineConfig(), SerialLineConfig)
    can_line: SerialLineConfig = instance(SerialLineConfig(), SerialLineConfig)
    amu_pty: bool = flag(True)
    """Also serve the AMU's serial text output on a pty of its own (endpoint ``amu_pty``)."""
    amu_line: SerialLineConfig = instance(SerialLineConfig(baud=TEXT_BAUD), SerialLineConfig)
    scip: ScipSensorConfig = instance(ScipSensorConfig(), ScipSensorConfig)
    scip_faults: ScipFaults = instance(ScipFaults(), ScipFaults)
    amu_faults: CanFaults = instance(CanFaults(), CanFaults)


@dataclass
class Backends:
    """The bench's device models (tilt and wheels optional until their drivers exist)."""

    lrf: LrfBackend
    amu: AmuBackend
    tilt: TiltBackend | None = None
    wheels: WheelBackend | None = None


class DeviceSet:
    """Starts the SCIP sensor (TCP + pty) and the SLCAN adapter with its bus (pty) for a run folder.

    The ptys are linked as RUN/lrf.pty, RUN/can.pty, RUN/amu.pty; given ``pty_dir``, as PTY_DIR/lrf,
    PTY_DIR/can, PTY_DIR/amu instead: stable names, as udev gives a real device, that a host's config
    can name across restarts of the devices.
    """

    def __init__(self, run_dir: str | Path, backends: Backends,
                 config: DeviceSetConfig | None = None, pty_dir: str | Path | None = None,
                 fault_plan: FaultPlan | None = None) -> None:
        self.run_dir = Path(run_dir)
        self.fault_plan = fault_plan if fault_plan is not None else FaultPlan()
        """The run's scheduled faults (firmware_sim/fault_plan.py), asked by every device; ticked first."""
        self.pty_dir = Path(pty_dir) if pty_dir is not None else None
        self.config = config or DeviceSetConfig()
        self.backends = backends
        self.lrf = ScipSensor(backends.lrf, self.config.scip, self.config.scip_faults,
                              fault_plan=self.fault_plan)
        self.bus = CanBus(fault_plan=self.fault_plan)  # its nodes (adapter, motors, AMU) ask its plan
        self.adapter = SlcanAdapter(self.bus)
        # motors before the AMU: a status goes out before an AMU cycle of the same time (can/bus.py)
        self.motors = attach_motors(self.bus, backends.tilt, backends.wheels)
        self.amu = AmuDevice(self.bus, backends.amu, self.config.amu_faults)
        self.amu_text = AmuTextDevice(backends.amu, self.config.amu_faults, fault_plan=self.fault_plan)
        self._ports: list[TcpServer | PtyPort] = []
        self.endpoints: dict[str, str] = {}
        self.tap = None
        """Optional port_io.Tap given to every port at start (the run recorder's raw channels)."""
        self.port_faults: PortFaults | None = None
        """The port-level faults of the plan (firmware_sim/port_faults.py), once the ports are open."""

    def start(self) -> dict[str, str]:
        """Open every port; returns the endpoints by name (lrf_tcp, lrf_pty, can_pty, amu_pty)."""
        try:
            tcp = TcpServer(self.lrf.tcp_factory(), self.config.host, self.config.lrf_tcp_port, "lrf").start()
            self._ports.append(tcp)
            self.endpoints["lrf_tcp"] = tcp.url
            if self.config.lrf_pty:
                pty = self._pty("lrf", self.lrf.connect, SerialLine(self.config.lrf_line),
                                absent_bytes=LRF_PTY_ABSENT_BYTES).start()
                self._ports.append(pty)
                self.endpoints["lrf_pty"] = pty.path
            can = self._pty("can", self.adapter.connect, SerialLine(self.config.can_line),
                            absent_bytes=ADAPTER_FIFO_BYTES).start()
            self._ports.append(can)
            self.endpoints["can_pty"] = can.path
            if self.config.amu_pty:
                line = SerialLine(self.config.amu_line)
                amu = self._pty("amu", self.amu_text.connect, line).start()
                self._ports.append(amu)
                self.endpoints["amu_pty"] = amu.path
        except Exception:
            self.stop()
            raise

        for port in self._ports:
            port.tap = self.tap
        self.port_faults = PortFaults(self.fault_plan, tcp, self._port_named("lrf"), self._port_named("can"),
                                      self.adapter.power_cycle, self.lrf)
        return dict(self.endpoints)

    def _port_named(self, name: str) -> PtyPort | None:
        return next((p for p in self._ports if isinstance(p, PtyPort) and p.name == name), None)

    def _pty(self, name: str, connect: SessionFactory, line: SerialLine,
             absent_bytes: int | None = None) -> PtyPort:
        """A pty port linked in the run folder, or under its stable name in pty_dir."""
        if self.pty_dir is None:
            return PtyPort(self.run_dir, name, connect, line, absent_bytes=absent_bytes)
        return PtyPort(self.pty_dir, name, connect, line, absent_bytes=absent_bytes, link_name=name)

    def pty_devices(self) -> dict[str, str]:
        """The pty endpoints' current devices (/dev/pts/N) by endpoint name (lrf_pty, can_pty...)."""
        return {f"{port.name}_pty": port.device for port in self._ports if isinstance(port, PtyPort)}

    def tick(self, now_s: float) -> None:
        """Advance every device and paced line to simulated time now_s."""
        self.fault_plan.tick(now_s)
        if self.port_faults is not None:
            self.port_faults.tick(now_s)
        self.lrf.tick(now_s)
        self.bus.tick(now_s)
        self.amu_text.tick(now_s)
        for port in self._ports:
            if isinstance(port, PtyPort):
                port.tick(now_s)

    def stop(self) -> None:
        """Close every port (idempotent)."""
        self.port_faults = None
        while self._ports:
            self._ports.pop().stop()
        self.endpoints.clear()
