"""AMU attitude sensor: AMU-3002A Lite CAN frames and the AMU-1802-style text line.

Sourced facts (kamui and ceres_amu drivers) are constants below; every ASSUMED fact is in ASSUMPTIONS.
Sensor axes: x forward, y right, z down. Project axes (docs/conventions.md): X right, Y forward, Z up.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, fields

from estimator.errors import ConfigError, ProtocolError
from estimator.protocols.deframing import DeframerStats, LineSplitter
from estimator.protocols.samples import AttitudeSample
from estimator.protocols.slcan import CanFrame


@dataclass(frozen=True)
class Assumption:
    """One fact about the AMU that no public source confirms."""

    value: object
    note: str

    def number(self) -> float:
        """The value as a float (ConfigError if it is no number)."""
        if isinstance(self.value, bool) or not isinstance(self.value, int | float):
            raise ConfigError(f"AMU assumption {self.value!r} ({self.note}) is no number")
        return float(self.value)

    def integer(self) -> int:
        """The value as an int (ConfigError if it is no integer)."""
        if isinstance(self.value, bool) or not isinstance(self.value, int):
            raise ConfigError(f"AMU assumption {self.value!r} ({self.note}) is no integer")
        return self.value


ASSUMPTIONS: dict[str, Assumption] = {
    "output_rate_hz": Assumption(50.0, "the paper's sampling rate"),
    "frame_bytes": Assumption(6, "three int16 per frame, no padding to 8"),
    "frame_order": Assumption((0x041, 0x042, 0x043), "angles, rates, accelerations within one cycle"),
    "start_only_output": Assumption(True, "no output until the start command 0x050 01 01"),
    "yaw_range_deg": Assumption((-180.0, 180.0), "yaw wraps into [-180, 180)"),
    "euler_order": Assumption("ZYX", "aerospace yaw-pitch-roll about x fwd, y right, z down"),
    "rates_are_body_rates": Assumption(True, "0x042 are gyro rates about the sensor axes"),
    "axis_mapping": Assumption(
        "roll=+roll, pitch=+pitch, yaw=-yaw",
        "project X=y_s, Y=x_s, Z=-z_s turns Rz(psi)Ry(theta)Rx(phi) (NED) into Rz(-psi)Rx(theta)Ry(phi)"),
    "text_status_bits": Assumption("0x0001..0x0009 faults", "AMU-1802 status word coding uncertain"),
    "text_decimals": Assumption(4, "digits after the point in the text line"),
    "text_baud": Assumption(115200, "the text port's baud rate: the ten-field line (about 80 bytes) at "
                                    "50 Hz needs 40 kbit/s, more than the AMU-1802's 38400"),
}
"""Everything assumed about the AMU, in one place (AMU.md asks for it); the codec uses these values."""

ID_ANGLES = 0x041
ID_RATES = 0x042
ID_ACCEL = 0x043
ID_COMMAND = 0x050
DEG_PER_COUNT = 1 / 128
DPS_PER_COUNT = 1 / 64
G_PER_COUNT = 1 / 8192
RATE_HZ = ASSUMPTIONS["output_rate_hz"].number()
TEXT_MODE_COMMAND = b"t05020707\r"
"""What the AMU-1802 driver writes on open (SLCAN-formed 0x050 07 07: float text output)."""
_INT16 = (-32768, 32767)


@dataclass(frozen=True)
class AmuAngles:
    """Frame 0x041 in the sensor's axes (deg)."""

    roll_deg: float
    pitch_deg: float
    yaw_deg: float


@dataclass(frozen=True)
class AmuRates:
    """Frame 0x042 in the sensor's axes (deg/s)."""

    roll_dps: float
    pitch_dps: float
    yaw_dps: float


@dataclass(frozen=True)
class AmuAccel:
    """Frame 0x043 in the sensor's axes (G)."""

    ax_g: float
    ay_g: float
    az_g: float


@dataclass(frozen=True)
class AmuCommand:
    """Frame 0x050: start (``01 01``) or stop (``00 00``) the output."""

    start: bool


AmuMessage = AmuAngles | AmuRates | AmuAccel | AmuCommand
_SCALE: dict[type[AmuAngles | AmuRates | AmuAccel], tuple[int, float]] = {
    AmuAngles: (ID_ANGLES, DEG_PER_COUNT), AmuRates: (ID_RATES, DPS_PER_COUNT),
    AmuAccel: (ID_ACCEL, G_PER_COUNT)}
_BY_ID = {ident: (cls, scale) for cls, (ident, scale) in _SCALE.items()}


def encode_amu(message: AmuMessage, clip: bool = False) -> CanFrame:
    """CAN frame of a message; out-of-range values raise ConfigError, or saturate with ``clip``."""
    if isinstance(message, AmuCommand):
        return CanFrame(ID_COMMAND, b"\x01\x01" if message.start else b"\x00\x00")
    ident, scale = _SCALE[type(message)]
    values = [getattr(message, f.name) for f in fields(message)]
    if isinstance(message, AmuAngles):
        values[2] = wrap_deg(values[2])
    counts = [_to_count(v, scale, f.name, clip) for v, f in zip(values, fields(message), strict=True)]
    return CanFrame(ident, struct.pack("<3h", *counts))


def decode_amu(frame: CanFrame) -> AmuMessage:
    """Message of one AMU frame; ProtocolError for a foreign ID or a wrong length."""
    if frame.is_remote or frame.is_extended:
        raise ProtocolError(f"AMU frames are standard data frames, got {frame}", raw=frame.data)
    if frame.arbitration_id == ID_COMMAND:
        if frame.data not in (b"\x01\x01", b"\x00\x00"):
            raise ProtocolError(f"AMU command {frame.data.hex()} is neither 0101 nor 0000", raw=frame.data)
        return AmuCommand(frame.data == b"\x01\x01")
    if frame.arbitration_id not in _BY_ID:
        raise ProtocolError(f"0x{frame.arbitration_id:03X} is no AMU frame (0x041..0x043, 0x050)",
                            raw=frame.data)
    if len(frame.data) != ASSUMPTIONS["frame_bytes"].value:
        raise ProtocolError(f"AMU frame 0x{frame.arbitration_id:03X} has {len(frame.data)} bytes, expected 6",
                            raw=frame.data)
    cls, scale = _BY_ID[frame.arbitration_id]
    return cls(*(c * scale for c in struct.unpack("<3h", frame.data)))


def wrap_deg(angle_deg: float) -> float:
    """Angle wrapped into [-180, 180)."""
    return (angle_deg + 180.0) % 360.0 - 180.0


def attitude_sample(angles: AmuAngles, t_s: float, rates: AmuRates | None = None) -> AttitudeSample:
    """The project's AttitudeSample (rad, X right / Y forward / Z up) from sensor-axis angles and rates."""
    r = rates or AmuRates(0.0, 0.0, 0.0)
    return AttitudeSample(
        t_s=t_s,
        roll_rad=math.radians(angles.roll_deg),
        pitch_rad=math.radians(angles.pitch_deg),
        yaw_rad=math.radians(wrap_deg(-angles.yaw_deg)),
        roll_rate=math.radians(r.roll_dps),
        pitch_rate=math.radians(r.pitch_dps),
        yaw_rate=math.radians(-r.yaw_dps),
    )


def amu_from_attitude(sample: AttitudeSample) -> tuple[AmuAngles, AmuRates]:
    """Inverse of ``attitude_sample``: what the sensor reports for a project attitude (for emulators)."""
    angles = AmuAngles(math.degrees(sample.roll_rad), math.degrees(sample.pitch_rad),
                       wrap_deg(-math.degrees(sample.yaw_rad)))
    rates = AmuRates(math.degrees(sample.roll_rate), math.degrees(sample.pitch_rate),
                     -math.degrees(sample.yaw_rate))
    return angles, rates


def accel_project_g(accel: AmuAccel) -> tuple[float, float, float]:
    """Acceleration (G) along the project's X right, Y forward, Z up from the sensor's x, y, z."""
    return (accel.ay_g, accel.ax_g, -accel.az_g)


def _to_count(value: float, scale: float, name: str, clip: bool) -> int:
    if not math.isfinite(value):
        raise ConfigError(f"{name}={value}: must be finite")
    count = round(value / scale)
    lo, hi = _INT16
    if lo <= count <= hi:
        return count
    if clip:
        return max(lo, min(hi, count))
    raise ConfigError(f"{name}={value}: allowed {lo * scale}..{hi * scale} (int16 at {scale} per count)")


# --- the AMU-1802-style text line -------------------------------------------------------------
TEXT_FIELDS = 10


@dataclass(frozen=True)
class AmuTextSample:
    """One text line: angles (deg), rates (deg/s), accelerations (G) in sensor axes, and the status word."""

    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    roll_dps: float
    pitch_dps: float
    yaw_dps: float
    ax_g: float
    ay_g: float
    az_g: float
    status: int = 0

    def __post_init__(self) -> None:
        if not 0 <= self.status <= 0xFFFF:
            raise ConfigError(f"status={self.status}: allowed 0..0xFFFF")
        for f in fields(self)[:9]:
            if not math.isfinite(getattr(self, f.name)):
                raise ConfigError(f"{f.name}={getattr(self, f.name)}: must be finite")

    def angles(self) -> AmuAngles:
        """The angles part."""
        return AmuAngles(self.roll_deg, self.pitch_deg, self.yaw_deg)

    def rates(self) -> AmuRates:
        """The rates part."""
        return AmuRates(self.roll_dps, self.pitch_dps, self.yaw_dps)


def encode_text_line(sample: AmuTextSample) -> bytes:
    """``roll,pitch,yaw,rr,pr,yr,ax,ay,az,0xSSSS`` and CR."""
    digits = ASSUMPTIONS["text_decimals"].value
    numbers = [f"{getattr(sample, f.name):.{digits}f}" for f in fields(sample)[:9]]
    return ",".join([*numbers, f"0x{sample.status:04X}"]).encode("ascii") + b"\r"


def decode_text_line(line: bytes) -> AmuTextSample:
    """Decode one text line (CR/LF optional); ProtocolError unless exactly ten finite numeric fields."""
    parts = line.strip(b"\r\n").split(b",")
    if len(parts) != TEXT_FIELDS:
        raise ProtocolError(f"AMU text line has {len(parts)} fields, expected {TEXT_FIELDS}", raw=line)
    try:
        r, p, y, rr, pr, yr, ax, ay, az = (float(part) for part in parts[:9])
        status = int(parts[9], 0)
        return AmuTextSample(r, p, y, rr, pr, yr, ax, ay, az, status=status)
    except (ValueError, ConfigError) as exc:
        raise ProtocolError(f"bad AMU text line {line[:80]!r}: {exc}", raw=line) from None


class AmuTextDeframer:
    """Lines ended by CR (or LF); lines without exactly ten finite numeric fields are counted and dropped."""

    def __init__(self, max_line: int = 160) -> None:
        self.stats = DeframerStats()
        self._lines = LineSplitter(b"\r\n", max_line, self.stats)

    def feed(self, chunk: bytes) -> list[AmuTextSample]:
        """Samples completed by ``chunk``."""
        out = []
        for line, _ in self._lines.feed(chunk):
            if not line:
                continue
            try:
                out.append(decode_text_line(line))
            except ProtocolError:
                self.stats.bad_frames += 1
                self.stats.dropped_bytes += len(line) + 1
        self.stats.frames += len(out)
        return out
