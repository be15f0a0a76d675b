"""The fuzz targets: every decoder and deframer of the project, its valid seed inputs and the errors it may
raise on bad input (its own, documented ones); any other exception, or an input that takes more than a
second, is a finding.

A deframer (``*_deframer``, ``*_lines``) takes a stream fed in uneven pieces and must never raise: it
counts and drops what it cannot decode. A decoder raises its documented error (ProtocolError,
PacketError, ConfigError for files) and nothing else. The file targets write the input to a file in a
private temporary folder and load it as the command line would.
"""

from __future__ import annotations

import atexit
import contextlib
import copy
import inspect
import shutil
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError, PacketError, ProtocolError
from estimator.protocols import amu, motors, scip, slcan
from estimator.protocols.telemetry import commands as tc
from estimator.protocols.telemetry import decode_datagram, decode_packet, encode_packet, split_packets
from estimator.protocols.telemetry.definitions import PACKETS, TAG_BYTES

ROOT = Path(__file__).resolve().parents[2]
KEY = bytes(range(1, 33))
"""The command key of the command targets (32 bytes, not all one byte)."""
PIECES = (1, 3, 7, 64, 2, 512, 5)
"""The piece sizes a deframer is fed in, in turn (a stream never arrives in whole frames)."""


@dataclass(frozen=True)
class Target:
    """One decoder under fuzz: how to run an input, what it may raise, its seeds, tokens and CI budget."""

    name: str
    doc: str
    run: Callable[[bytes], object]
    seeds: Callable[[], list[bytes]]
    allowed: tuple[type[BaseException], ...] = ()
    tokens: tuple[bytes, ...] = ()
    max_len: int = 4096
    ci_examples: int = 150
    """Inputs per decoder in the property tests (tests/fuzz/), the whole set under ~30 s on one core."""
    seed_cache: list[bytes] = field(default_factory=list, compare=False, repr=False)

    def seed_inputs(self) -> list[bytes]:
        """The valid inputs mutations start from (built once)."""
        if not self.seed_cache:
            self.seed_cache.extend(self.seeds())
        return self.seed_cache

    def check(self, data: bytes) -> None:
        """Run one input; the target's own errors are fine, anything else propagates."""
        with contextlib.suppress(self.allowed):
            self.run(data)


def pieces(data: bytes) -> list[bytes]:
    """``data`` cut in the uneven pieces of PIECES, in turn."""
    out, pos, i = [], 0, 0
    while pos < len(data):
        n = PIECES[i % len(PIECES)]
        out.append(data[pos:pos + n])
        pos, i = pos + n, i + 1
    return out


# --- SCIP (the LRF) ----------------------------------------------------------------------------------
def _scip_replies() -> list[bytes]:
    cmds = [scip.GdCommand(0, 20, 1), scip.GsCommand(10, 40, 3), scip.GeCommand(5, 12, 0),
            scip.MdCommand(0, 30, 2, 0, 0), scip.MsCommand(100, 110, 1, 1, 5), scip.MeCommand(0, 9, 1, 0, 1),
            scip.GdCommand(0, 760, 1, string="ab")]
    out = []
    for i, cmd in enumerate(cmds):
        n = cmd.n_values()
        ranges = [(37 * k + 11 * i) % 4000 for k in range(n)]
        inten = [(13 * k) % 3000 for k in range(n)] if cmd.INTENSITY else None
        out.append(scip.encode_scan_reply(cmd, 1000 * i + 7, ranges, inten, remaining=3))
    out.append(scip.encode_kv_reply(b"VV", [("VEND", "Hokuyo"), ("PROD", "UXM-30LX-EW"), ("FIRM", "1.0")]))
    out.append(scip.encode_kv_reply(b"II", [("STAT", "ok"), ("TIME", "0123")]))
    out.append(scip.encode_reply(b"TM1", "00", [scip.with_checksum(scip.encode_timestamp(123456))]))
    out += [scip.encode_reply(b"BM", "00"), scip.encode_reply(b"GD0000076001", "0E"),
            scip.encode_reply(b"XX", "0E"), scip.encode_reply(b"MD0000076001000", "00")]
    return out


def _scip_blocks() -> list[bytes]:
    return [r[:-2] for r in _scip_replies()]


def _scip_commands() -> list[bytes]:
    cmds = [scip.VvCommand(), scip.PpCommand(), scip.IiCommand(string="x.y"), scip.BmCommand(),
            scip.QtCommand(), scip.RsCommand(), scip.RtCommand(), scip.RbCommand(), scip.GdCommand(),
            scip.GsCommand(0, 100, 2), scip.GeCommand(), scip.MdCommand(0, 760, 1, 0, 0, "s"),
            scip.MsCommand(), scip.MeCommand(), scip.TmCommand(0), scip.TmCommand(2), scip.SsCommand(115200),
            scip.CrCommand(5), scip.HsCommand(1)]
    return [c.encode() for c in cmds] + [b"GD0000076001\r\n", b"MD0000076001000;abc@_\r"]


def _run_reply_deframer(data: bytes) -> None:
    deframer = scip.ReplyDeframer(max_reply_bytes=4096)
    for piece in pieces(data):
        for reply in deframer.feed(piece):
            _use_reply(reply)


def _use_reply(reply: scip.ScipReply | scip.ScanReply) -> None:
    """What the driver does with a reply: its items, timestamp or scan line."""
    if isinstance(reply, scip.ScanReply):
        reply.scan_line(0.0)
        return
    if reply.is_kv():
        reply.items()
    if reply.echo.startswith(b"TM"):
        with contextlib.suppress(ProtocolError):
            reply.timestamp_ms()


def _run_decode_reply(data: bytes) -> None:
    _use_reply(scip.decode_reply(data))


def _run_command_deframer(data: bytes) -> None:
    deframer = scip.CommandDeframer()
    for piece in pieces(data):
        for line in deframer.feed(piece):
            with contextlib.suppress(scip.ScipCommandError):
                scip.parse_command(line)


def _run_parse_command(data: bytes) -> None:
    command = scip.parse_command(data)
    command.encode()


def _run_scip_codec(data: bytes) -> None:
    for width in (2, 3, 4):
        with contextlib.suppress(ProtocolError):
            scip.decode_values(data, width)
    for fn in (scip.decode_timestamp, scip.strip_checksum, scip.decode_kv_line, _join_lines):
        with contextlib.suppress(ProtocolError):
            fn(data)
    scip.decode_int(data[:4])


def _join_lines(data: bytes) -> bytes:
    return scip.join_data_lines(data.split(b"\n"))


SCIP_TOKENS = (b"\n", b"\n\n", b"\r", b"\r\n", b";", b":", b"00P", b"99b", b"GD", b"MD", b"ME", b"GE", b"VV",
               b"TM1", b"0000", b"0760", b"99", b"0E", b"0C")


# --- SLCAN, AMU, motors (the CAN side) ---------------------------------------------------------------
def _slcan_host_stream() -> list[bytes]:
    frames = [slcan.CanFrame(0x041, b"\x01\x02\x03\x04\x05\x06"), slcan.CanFrame(0x1ABCDE, b"\xff", True),
              slcan.CanFrame(0x7FF, dlc=8, is_remote=True), slcan.CanFrame(0x123, b""),
              slcan.CanFrame(0x1FFFFFFF, b"12345678", True), slcan.CanFrame(0x050, dlc=2, is_remote=True,
                                                                             is_extended=True)]
    out = [slcan.encode_frame(f) for f in frames]
    out += [slcan.encode_frame(frames[0])[:-1] + b"EA5F\r", b"\r", b"\x07", b"z\r", b"Z\r", b"V1013\r",
            b"v1013\r", b"NRB01\r", b"FA4\r", b"F00\r"]
    return [*out, b"".join(out)]


def _slcan_adapter_stream() -> list[bytes]:
    out = [b"S8\r", b"S6\r", b"s4014\r", b"O\r", b"L\r", b"C\r", b"V\r", b"v\r", b"N\r", b"F\r", b"Z1\r",
           b"Z0\r", b"\r", b"t0502010\r\n", b"T1ABCDE0F2AABB\r", b"r7FF8\n", b"R000000500\r"]
    return [*out, b"S8\rO\rt05020101\rF\rC\r", b"".join(out)]


def _run_slcan_deframer(role: str) -> Callable[[bytes], None]:
    def run(data: bytes) -> None:
        deframer = slcan.SlcanDeframer(role)  # type: ignore[arg-type]
        for piece in pieces(data):
            deframer.feed(piece)
    return run


def _run_slcan_lines(data: bytes) -> None:
    for decode in (slcan.decode_frame, slcan.decode_command, slcan.decode_reply):
        with contextlib.suppress(ProtocolError):
            decode(data)


def _run_slcan_adapter(data: bytes) -> None:
    from firmware_sim.can.bus import CanBus
    from firmware_sim.can.slcan_adapter import HostLines, SlcanAdapter

    lines = HostLines()
    for piece in pieces(data):
        lines.feed(piece)
    adapter = SlcanAdapter(CanBus())
    written: list[bytes] = []
    adapter.connect(written.append)
    for piece in pieces(data):
        adapter.feed(piece)
        adapter.on_frame(slcan.CanFrame(0x041, b"\x00" * 6), adapter.now_s)


SLCAN_TOKENS = (b"\r", b"\n", b"\x07", b"t", b"T", b"r", b"R", b"S8", b"O", b"C", b"F", b"Z1", b"s", b"8",
                b"050", b"1FFFFFFF", b"FFFF", b"z")


def frame_bytes(frame: slcan.CanFrame) -> bytes:
    """A CAN frame as a fuzz input: flags (bit 0 extended, bit 1 remote), dlc, 4 id bytes, data."""
    flags = int(frame.is_extended) | 2 * int(frame.is_remote)
    return bytes([flags, frame.dlc or 0]) + frame.arbitration_id.to_bytes(4, "big") + frame.data


def bytes_frame(data: bytes) -> slcan.CanFrame:
    """The CAN frame of a fuzz input (any bytes make a frame: the id is masked, the data cut to 8)."""
    head = data[:6].ljust(6, b"\0")
    extended, remote = bool(head[0] & 1), bool(head[0] & 2)
    ident = int.from_bytes(head[2:6], "big") & (0x1FFFFFFF if extended else 0x7FF)
    if remote:
        return slcan.CanFrame(ident, b"", extended, True, head[1] % 9)
    return slcan.CanFrame(ident, data[6:14], extended)


def _amu_frames() -> list[bytes]:
    messages: list[amu.AmuMessage] = [amu.AmuAngles(1.5, -2.25, 179.0), amu.AmuRates(0.5, -100.0, 3.0),
                                      amu.AmuAccel(0.01, -0.02, 1.0), amu.AmuCommand(True),
                                      amu.AmuCommand(False)]
    return [frame_bytes(amu.encode_amu(m)) for m in messages]


def _run_amu_frame(data: bytes) -> None:
    message = amu.decode_amu(bytes_frame(data))
    if isinstance(message, amu.AmuAngles):
        amu.attitude_sample(message, 0.0)


def _amu_lines() -> list[bytes]:
    samples = [amu.AmuTextSample(1.0, -2.0, 179.5, 0.1, 0.2, -0.3, 0.01, 0.02, 0.99, 0),
               amu.AmuTextSample(-90.0, 45.0, -180.0, 300.0, -300.0, 0.0, -2.0, 2.0, -1.0, 0xFFFF)]
    lines = [amu.encode_text_line(s) for s in samples]
    return [*lines, lines[0] + b"\n" + lines[1], b"1,2,3,4,5,6,7,8,9,0x0\r\n"]


def _run_amu_text_line(data: bytes) -> None:
    sample = amu.decode_text_line(data)
    sample.angles()
    deframer = amu.AmuTextDeframer()
    for piece in pieces(data):
        deframer.feed(piece)


class _StillBackend:
    """An AMU backend at rest (the text device's feed asks it the time)."""

    def now_s(self) -> float:
        return 0.0

    def attitude_at(self, t_s: float) -> object:
        from estimator.protocols.samples import AttitudeSample

        return AttitudeSample(t_s=t_s, roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0)


def _run_amu_text_device(data: bytes) -> None:
    from firmware_sim.amu_text import AmuTextDevice

    device = AmuTextDevice(_StillBackend())  # type: ignore[arg-type]
    written: list[bytes] = []
    device.connect(written.append)
    for i, piece in enumerate(pieces(data)):
        device.feed(piece)
        device.tick(0.02 * i)


AMU_TOKENS = (b",", b"\r", b"\n", b"0x", b"0xFFFF", b"0x10000", b"nan", b"inf", b"-", b".", b"e", b"t0502",
              b"0707", b"0101", b"0000")


def _motor_frames() -> list[bytes]:
    messages: list[motors.MotorMessage] = [
        motors.BusSync(123456, 7), motors.TiltCommand(45.0, 7.0),
        motors.TiltStatus(-12.5, 99, motors.DriverState.MOVING, motors.TiltFault.ENCODER),
        *(motors.WheelCommand(w, 1.5 - w) for w in range(4)),
        *(motors.WheelStatus(w, -1000 * w, 16777215, motors.DriverState.FAULT, motors.WheelFault(w))
          for w in range(4))]
    return [frame_bytes(motors.encode_motor(m)) for m in messages]


def _run_motor(data: bytes) -> None:
    message = motors.decode_motor(bytes_frame(data))
    if isinstance(message, motors.TiltStatus):
        message.sample(0.0)


# --- telemetry packets and commands ------------------------------------------------------------------
def _neutral(f: object) -> object:
    """A value a field takes: its first choice, its lower bound or 0 (a list of them for an array)."""
    if f.type.startswith("str"):  # type: ignore[attr-defined]
        return ""
    choices, bounds = getattr(f, "choices", None), getattr(f, "bounds", None)
    one = min(choices) if choices else max(0, bounds[0]) if bounds and bounds[0] <= 0 <= bounds[1] else \
        bounds[0] if bounds else 0
    if f.type.startswith("u") or f.type.startswith("i"):  # type: ignore[attr-defined]
        one = int(one)
    return [one] * f.count if f.count > 1 else one  # type: ignore[attr-defined]


def _telemetry_packets(key: bytes | None = None) -> list[bytes]:
    from estimator.protocols.telemetry.examples import DEFAULTS

    tagged = {"key": key} if key is not None else {}
    out = []
    for i, (name, d) in enumerate((n, d) for n, d in PACKETS.items() if d.kind == "tm"):
        values = {f.name: _neutral(f) for f in d.fields}  # every field (the table may outgrow the examples)
        values.update({k: v for k, v in DEFAULTS.get(name, {}).items() if k in values})
        out.append(encode_packet(name, 100.0 + i, values, i, **tagged))
    return [*out, b"".join(out[:4]), b"".join(out[-3:])]


def _run_telemetry(data: bytes) -> None:
    for packet in decode_datagram(data):
        dict(packet.values)
        assert isinstance(packet.bench_only, bool)


def _run_telemetry_split(data: bytes) -> None:
    """Every packet of a damaged buffer up to the damage, each decoded on its own."""
    with contextlib.suppress(PacketError):
        for raw in split_packets(data):
            with contextlib.suppress(PacketError):
                decode_packet(raw)


TAGGED = "key" in inspect.signature(encode_packet).parameters
"""Whether telemetry carries a tag (authenticated telemetry): then its target decodes with the key."""


def _run_telemetry_tagged(data: bytes) -> None:
    """Tagged telemetry decoded with the key; the last packet's tag made valid again (so that a mutated
    packet reaches its fields), the datagram decoded as it came and so re-tagged."""
    from estimator.protocols.telemetry import codec

    if not TAGGED:
        _run_telemetry(data)
        return
    decode = codec.decode_datagram
    with contextlib.suppress(PacketError):
        decode(data, KEY)  # type: ignore[call-arg]
    if len(data) > TAG_BYTES:
        body = data[:-TAG_BYTES]
        data = body + codec.telemetry_tag(KEY, body)  # type: ignore[attr-defined]
    decode(data, KEY)  # type: ignore[call-arg]


def _commands() -> list[bytes]:
    out = []
    for i, (name, d) in enumerate((n, d) for n, d in PACKETS.items() if d.kind == "tc"):
        values = {f.name: "" if f.type.startswith("str") else [1] * f.count if f.count > 1 else 1
                  for f in d.fields}
        out.append(tc.encode_command(name, i + 1, KEY, values))
    return out


def _run_command(data: bytes) -> None:
    tc.peek_command(data)
    gate = tc.CommandGate(KEY)
    for _ in range(2):  # the second is a replay
        with contextlib.suppress(PacketError):
            gate.check(data)
    tc.decode_command(data, KEY)


def _run_command_retagged(data: bytes) -> None:
    """A mutated command with its tag made valid again, so that the fields and sequence are reached."""
    body = data[:-TAG_BYTES] if len(data) > TAG_BYTES else data
    _run_command(body + tc.tag(KEY, body))


# --- recordings (MCAP) -------------------------------------------------------------------------------
@cache
def workdir() -> Path:
    """A private temporary folder for the file targets (removed at exit)."""
    shm = Path("/dev/shm")  # memory, where there is one: a file target writes every input
    path = Path(tempfile.mkdtemp(prefix="rover-fuzz-", dir=shm if shm.is_dir() else None))
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    return path


def _recordings() -> list[bytes]:
    """The project's recording (zstd chunks) and two plainer ones (plain chunks, no chunks): a mutation
    of a compressed chunk mostly fails its CRC, one of a plain record reaches the record's fields."""
    from mcap.writer import CompressionType, Writer

    from estimator.protocols import recording

    packets = _telemetry_packets()
    path = workdir() / "seed.mcap"
    writer = recording.RecordingWriter(path, schema_text="# telemetry", clock_ns=lambda: 1_000_000)
    writer.metadata("run", {"scenario": "slip_ramp", "mode": "hil"})
    for j, data in enumerate(packets[:6]):
        writer.add(recording.TELEMETRY if j % 3 else recording.TRUTH, data, log_time_ns=1000 * j)
    writer.add(recording.raw_topic("lrf", "from_device"), b"GD\n00P\n\n", log_time_ns=9000)
    writer.close()
    out = [path.read_bytes()]
    for chunked in (True, False):
        with open(path, "wb") as f:
            plain = Writer(f, compression=CompressionType.NONE, use_chunking=chunked)
            plain.start(profile="", library="fuzz")
            schema = plain.register_schema(recording.PACKET_SCHEMA, "markdown", b"# telemetry")
            ids = [plain.register_channel(t, recording.PACKET_ENCODING, schema)
                   for t in recording.PACKET_TOPICS]
            plain.add_metadata("run", {"scenario": "slip_ramp"})
            for j, data in enumerate(packets[:5]):
                plain.add_message(ids[j % 2 * 2], log_time=1000 * j, data=data, publish_time=0, sequence=j)
            plain.finish()  # type: ignore[no-untyped-call]
        out.append(path.read_bytes())
    return out


def _run_recording(data: bytes) -> None:
    """A file with the MCAP head is opened as the GSE opens it (which reads it whole with read_recording);
    any other is read with read_recording, then refused by the GSE at its head."""
    from estimator.protocols.recording import read_recording
    from gse.link.replay import PLAYED_TOPICS, Player
    from gse.link.replay_file import MCAP_MAGIC, open_recording

    path = workdir() / "input.mcap"
    path.write_bytes(data)
    if not data.startswith(MCAP_MAGIC):
        read_recording(path).counts()
    try:
        rec = open_recording(path, PLAYED_TOPICS)
    except ConfigError:
        return
    player = Player(rec)
    for raw in player.data:
        with contextlib.suppress(PacketError):
            decode_datagram(raw)
    assert isinstance(player.damage, str)


MCAP_TOKENS = (b"\x89MCAP0\r\n", b"\x00" * 8, b"\xff" * 8, b"\x01", b"\x02", b"\x03", b"\x04", b"\x05",
               b"\x06", b"\x07", b"\x08", b"\x09", b"\x0a", b"\x0b", b"\x0c", b"\x0d", b"\x0e", b"\x0f",
               b"zstd", b"lz4", b"/telemetry")


# --- scenario, campaign and suite files --------------------------------------------------------------
def _library(folder: str) -> list[bytes]:
    return [p.read_bytes() for p in sorted((ROOT / folder).glob("*.toml"))]


def _toml_file(data: bytes, name: str = "fuzz.toml", sub: str = "") -> Path:
    folder = workdir() / sub if sub else workdir()
    folder.mkdir(exist_ok=True)
    path = folder / name
    path.write_bytes(data)
    return path


def _scenario_seeds() -> list[bytes]:
    faults = ROOT / "scenarios" / "library" / "faults"
    shutil.copy(faults / "fault_base.toml", workdir() / "fault_base.toml")  # what a fault file extends
    return _library("scenarios/library") + _library("scenarios/library/faults")[:8]


def _run_scenario(data: bytes) -> None:
    from scenarios.format.loader import load_scenario

    load_scenario(_toml_file(data))


SMALL_CAMPAIGNS = (
    b'[campaign]\nname = "c"\nscenario = "flat_standing"\nseeds = [0, 1]\n[grid]\n'
    b'"rover.speed_m_s" = [0.01, 0.02]\n',
    b'[campaign]\nname = "r"\nscenario = ["slip_ramp", "slip_steps"]\nseeds = {first = 3, count = 2}\n'
    b'samples = 2\nsample_seed = 4\nrequire_pass_rate = 0.5\n'
    b'[random]\n"lrf.noise_mm" = {uniform = [1.0, 5.0]}\n'
    b'"rover.speed_m_s" = {choice = [0.01, 0.02]}\n[set]\n"scenario.duration_s" = 10.0\n'
    b'[[criteria]]\nmetric = "slip_rmse"\nop = "<="\nvalue = 0.05\n',
    b'[campaign]\nname = "l"\nscenario = "ramp_pitch"\nmeasure = "scenario"\n[grid.attitude]\n'
    b'none = {"attitude_error.mode" = "none"}\npm1 = {"attitude_error.mode" = "uniform", '
    b'"attitude_error.bound_deg" = 1.0}\n',
)
MAX_CHECKED_RUNS = 8
"""A campaign that parses into more runs has its file checked but not every run's scenario: each run is
a scenario (fuzzed by scenario_file), and checking them all is work in proportion to the campaign."""


_BASES: dict[tuple[str, str], tuple[dict[str, Any] | None, list[tuple[str, str]]]] = {}
BaseReader = Callable[[str, Path, list[tuple[str, str]]], "dict[str, Any] | None"]


@cache
def _library_names() -> frozenset[str]:
    from scenarios.registry import library_files

    return frozenset(library_files())


def _cached(read_base: BaseReader) -> BaseReader:
    """A campaign's base scenario read and checked once per library name (a function of files that do not
    change while fuzzing; the scenario files are fuzzed by scenario_file), a copy each time."""
    def base(scenario: str, here: Path, problems: list[tuple[str, str]]) -> dict[str, Any] | None:
        if scenario not in _library_names():
            return read_base(scenario, here, problems)
        key = (scenario, str(here))
        if key not in _BASES:
            found: list[tuple[str, str]] = []
            _BASES[key] = (read_base(scenario, here, found), found)
        data, found = _BASES[key]
        problems.extend(found)
        return copy.deepcopy(data)
    return base


def _run_campaign(data: bytes) -> None:
    """load_campaign's steps (read, parse, check every run), the run check up to MAX_CHECKED_RUNS."""
    import tomllib
    from unittest import mock

    from estimator.validation import loads_toml
    from scenarios.campaigns import spec
    from scenarios.campaigns.plan import check_runs

    path = _toml_file(data, sub="campaigns")
    try:
        parsed = loads_toml(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: {exc}") from None
    with mock.patch.object(spec, "_base", _cached(spec._base)):
        campaign, problems = spec.parse_campaign(parsed, str(path), path.parent)
    if campaign is not None and spec.run_count(campaign) > spec.MAX_RUNS:
        problems.append(("campaign", "too many runs"))
    elif campaign is not None and spec.run_count(campaign) <= MAX_CHECKED_RUNS:
        problems += check_runs(campaign)
    if problems or campaign is None:
        raise spec.CampaignFileError(str(path), problems)


SMALL_SUITE = (b'[suite]\nname = "s"\ndescription = "d"\n[[runs]]\nscenario = "flat_standing"\nname = "f"\n'
               b'seeds = [1, 2]\nmode = "direct"\n'
               b'set = {"rover.speed_m_s" = 0.02, scenario = {duration_s = 5.0}}\n'
               b'[[known_failures]]\nrun = "f-seed1"\nreason = "r"\n')


def _run_suite(data: bytes) -> None:
    from scenarios.suite.plan import plan_runs
    from scenarios.suite.spec import load_suite

    suite = load_suite(str(_toml_file(data, sub="suites")))
    if sum(len(entry.seeds or (0,)) for entry in suite.entries) <= MAX_CHECKED_RUNS:
        plan_runs(suite.entries)  # every run's scenario loaded with the entry's settings, as run does


TOML_TOKENS = (b"\n", b"=", b'"', b"'", b"[", b"]", b"[[", b"]]", b"{", b"}", b",", b".", b'"""', b"#",
               b"true", b"false", b"extends = ", b"base = true\n", b"[scenario]\n", b"[[faults]]\n",
               b"[[criteria]]\n", b"seed = ", b"1979-05-27T07:32:00Z", b"nan", b"inf", b"\\u0000", b"\xff",
               b"[[runs]]\n", b'scenario = "slip_ramp"\n', b'include = ["*.toml"]\n', b"[grid]\n")


TOML = {"allowed": (ConfigError,), "tokens": TOML_TOKENS, "max_len": 16384}


TARGETS: dict[str, Target] = {t.name: t for t in (
    Target("scip_reply_deframer", "SCIP replies from the sensor's stream (ReplyDeframer.feed, host side)",
           _run_reply_deframer, lambda: [*_scip_replies(), b"".join(_scip_replies())], tokens=SCIP_TOKENS),
    Target("scip_decode_reply", "one SCIP reply block (decode_reply, its items, timestamp and scan line)",
           _run_decode_reply, _scip_blocks, (ProtocolError,), SCIP_TOKENS),
    Target("scip_command_deframer", "SCIP command lines on the device side (CommandDeframer + parse_command)",
           _run_command_deframer, lambda: [*_scip_commands(), b"".join(_scip_commands())],
           tokens=SCIP_TOKENS),
    Target("scip_parse_command", "one SCIP command line (parse_command with the UXM's rules, re-encoded)",
           _run_parse_command, _scip_commands, (ProtocolError,), SCIP_TOKENS),
    Target("scip_codec", "SCIP characters: 2/3/4-character values, timestamps, checksums, KEY:VALUE lines",
           _run_scip_codec, lambda: [b.split(b"\n")[-1] for b in _scip_blocks()] + [b"0000", b"VEND:x;c"],
           (ProtocolError,), SCIP_TOKENS),
    Target("slcan_host_deframer", "SLCAN from the adapter (SlcanDeframer role host: frames and replies)",
           _run_slcan_deframer("host"), _slcan_host_stream, tokens=SLCAN_TOKENS),
    Target("slcan_adapter_deframer", "SLCAN from the host (SlcanDeframer role adapter: frames and commands)",
           _run_slcan_deframer("adapter"), _slcan_adapter_stream, tokens=SLCAN_TOKENS),
    Target("slcan_decode", "one SLCAN line as a frame, a command and a reply (decode_frame/command/reply)",
           _run_slcan_lines, lambda: _slcan_host_stream() + _slcan_adapter_stream(), (ProtocolError,),
           SLCAN_TOKENS),
    Target("slcan_adapter", "the emulated adapter's command reader and session (firmware_sim HostLines, "
           "SlcanAdapter.feed on a bus)", _run_slcan_adapter, _slcan_adapter_stream, tokens=SLCAN_TOKENS),
    Target("amu_frame", "AMU CAN frames (decode_amu: angles, rates, accelerations, start/stop)",
           _run_amu_frame, _amu_frames, (ProtocolError,), max_len=32),
    Target("amu_text_line", "the AMU text line (decode_text_line, AmuTextDeframer)",
           _run_amu_text_line, _amu_lines, (ProtocolError,), AMU_TOKENS, max_len=1024),
    Target("amu_text_device", "the emulated AMU text port's command reader (firmware_sim AmuTextDevice.feed)",
           _run_amu_text_device, lambda: [b"t05020707\r", b"t05020101\n", b"t05020000\r\n", b"x\r"],
           tokens=AMU_TOKENS + SLCAN_TOKENS, max_len=1024),
    Target("motor_frame", "motor CAN messages from motors.dbc (decode_motor: sync, tilt, wheels)",
           _run_motor, _motor_frames, (ProtocolError,), max_len=32),
    Target("telemetry_datagram", "telemetry datagrams (decode_datagram: CCSDS packets back to back)",
           _run_telemetry, _telemetry_packets, (PacketError,)),
    Target("telemetry_split", "a damaged telemetry buffer packet by packet (split_packets, decode_packet)",
           _run_telemetry_split, _telemetry_packets),
    Target("telemetry_tagged", "authenticated telemetry (decode_datagram with the key; mutated, re-tagged)",
           _run_telemetry_tagged, lambda: _telemetry_packets(KEY if TAGGED else None), (PacketError,)),
    Target("command_packet", "uplink commands (peek_command, CommandGate.check twice, decode_command)",
           _run_command, _commands, (PacketError,)),
    Target("command_retagged", "uplink commands mutated and tagged again (reaches fields and sequence)",
           _run_command_retagged, _commands, (PacketError,)),
    Target("recording", "MCAP recordings (read_recording; the GSE's open_recording, Player and decode)",
           _run_recording, _recordings, tokens=MCAP_TOKENS, max_len=65536, ci_examples=60),
    Target("scenario_file", "scenario files (load_scenario of a .toml file)", _run_scenario, _scenario_seeds,
           ci_examples=60, **TOML),  # type: ignore[arg-type]
    Target("campaign_file", "campaign files (load_campaign; runs checked up to MAX_CHECKED_RUNS)",
           _run_campaign, lambda: [*_library("scenarios/campaigns/library"), *SMALL_CAMPAIGNS],
           ci_examples=25, **TOML),  # type: ignore[arg-type]
    Target("suite_file", "suite files (load_suite, plan_runs up to MAX_CHECKED_RUNS)", _run_suite,
           lambda: [*_library("scenarios/suites"), SMALL_SUITE], ci_examples=60, **TOML),  # type: ignore[arg-type]
)}
"""Every target by name."""


def names(only: Sequence[str] = ()) -> list[str]:
    """The targets to run (all, or those named; ConfigError for an unknown name)."""
    unknown = [n for n in only if n not in TARGETS]
    if unknown:
        raise ConfigError(f"unknown fuzz target(s) {', '.join(unknown)}; allowed: {', '.join(TARGETS)}")
    return list(only) or list(TARGETS)


__all__ = ["KEY", "TARGETS", "Target", "bytes_frame", "frame_bytes", "names", "pieces"]
