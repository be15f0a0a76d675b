"""The telemetry interface document: every packet kind (apid, fields, types, units) declared once.

Downlink (telemetry, TM) and uplink (commands, TC) are CCSDS space packets (CCSDS 133.0-B-2):

    primary header   6 bytes   version 0, type (TM 0 / TC 1), secondary header flag 1, apid (11 bits),
                               sequence flags 0b11 (unsegmented), sequence count (14 bits),
                               data length (bytes of the data field minus one)
    secondary header 8 bytes   TM: ``t_us``, int64 big-endian, the onboard device time in microseconds
                               TC: ``cmd_seq``, uint32, the command sequence number, ``key_id``
                               uint16, the id of the key that tagged it, then 2 zero bytes
    user data                  the kind's fields in order, big-endian, no padding
    TC only          32 bytes  HMAC-SHA256 tag over every byte before it (header, sequence number, fields)

The encoder and the decoder (``codec.py``, ``commands.py``) and ``docs/telemetry.md`` are all built
from the ``PACKETS`` table below, as the motor codec is from ``motors.dbc``. Bench-only kinds carry
the simulator's truth and the scenario's progress; they have their own apids (0x180..0x1BF) and are
marked ``bench_only`` so a ground tool never mixes them with the rover's data.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from types import MappingProxyType

from estimator.protocols.samples import LRF_ROTATION_S

TYPES = MappingProxyType({
    "u8": "B", "u16": "H", "u32": "I", "i16": "h", "i32": "i", "i64": "q", "f32": "f", "f64": "d",
})
"""Field types -> struct codes (big-endian). ``strN`` is N bytes of ASCII, NUL-padded."""
PRIMARY_HEADER_BYTES = 6
SECONDARY_HEADER_BYTES = 8
TAG_BYTES = 32
"""HMAC-SHA256 tag length at the end of every command packet (and of an authenticated telemetry packet)."""
DEVICE_TIME_LIMIT_S = 1e9
"""A packet's device time lies within +-1e9 s (31.7 years); a receiver refuses one outside (out_of_bounds)."""
ANGLE_LIMIT_RAD = 6.5
"""An angle field lies within +-6.5 rad (a turn and a little) or is NaN; outside it is refused. Every
bound is exact in float32, so a value the encoder takes is never refused once sent."""
POSITION_LIMIT_M = 1e4
"""A position field lies within +-10 km or is NaN."""
TILE_INDEX_LIMIT = 32
"""tile_ix and tile_iy lie in -32..31: the terrain map spans at most 64 x 64 tiles (1024 x 1024 cells,
20.48 m at the onboard's 2 cm cells); a receiver sizes its height grid by this, never by the indices."""
CELL_M_RANGE = (0.0, 1.0)
"""A reconstruction tile's cell size in metres (a ground tool refuses 0 and NaN: no map)."""
REPLAY_WINDOW_S = 10.0
"""An authenticated telemetry packet more than 10 s of device time behind the newest one of its origin
(rover or bench) is a replay: refused and counted (reason replayed)."""
LINES_PER_S = round(1.0 / LRF_ROTATION_S)
"""Scan lines per second (20): the rate of the per-line packets."""

LEVELS = MappingProxyType({0: "none", 1: "caution", 2: "warning", 3: "stuck"})
"""Stuck-risk levels (estimator.slip.alarms.Level)."""
LEVEL_THRESHOLDS = MappingProxyType({1: 0.3, 2: 0.5, 3: 0.9})
"""Default slip ratio that raises each level: the onboard's ``[alarm]`` caution, warning, stuck and
the ground tool's ``--thresholds`` (the one place these numbers are written)."""
PHASES = MappingProxyType({0: "idle", 1: "to_start", 2: "reference", 3: "return", 4: "moving", 5: "done"})
"""Phases of the onboard plan (estimator.onboard.controller)."""
REJECT_REASONS = MappingProxyType({
    0: "none", 1: "bad_tag", 2: "old_sequence", 3: "malformed", 4: "unknown_command",
    5: "bad_argument", 6: "not_applicable", 7: "unknown_key", 8: "sequence_out_of_window", 9: "truncated",
    10: "bad_length", 11: "unknown_apid", 12: "state_not_saved", 13: "wrong_source",
})
"""Why the onboard refused a command (command_reply.reason)."""
SCENARIO_STATES = MappingProxyType({0: "starting", 1: "running", 2: "judging", 3: "done", 4: "failed"})
"""States of a bench scenario run (scenario_progress.state)."""
TILE_CELLS = 16
"""A reconstruction tile is TILE_CELLS x TILE_CELLS height cells (row-major, x fastest)."""
PROFILE_POINTS = 96
"""Points of the latest scan line in a scan_profile packet (subsampled evenly, unused ones NaN-coded)."""
MISSING_I16 = -32768
"""int16 value of a missing height or point coordinate."""
ALL_ALARMS = 0xFFFF
"""ack_alarm.alarm_id that acknowledges every alarm."""
ALARM_IDS = 0xFFFF
"""alarm_event.alarm_id counts the changes modulo this (0..65534; 65535 is ALL_ALARMS)."""
ACK_WINDOW = 32
"""Alarm changes whose acknowledgement an alarm_acks packet carries: the latest 32 (one bit each)."""


@dataclass(frozen=True)
class Field:
    """One field: name, type (TYPES key or strN), unit ('' if none), count (>1: an array), meaning."""

    name: str
    type: str
    unit: str
    doc: str
    count: int = 1
    choices: MappingProxyType[int, str] | None = None
    bounds: tuple[float, float] | None = None
    """Allowed range of each value (both ends included; NaN passes a float field); None: the type's."""

    @property
    def code(self) -> str:
        """struct code of the field (with its count)."""
        if self.type.startswith("str"):
            return f"{int(self.type[3:])}s"
        return f"{self.count if self.count > 1 else ''}{TYPES[self.type]}"

    @property
    def size(self) -> int:
        """Bytes of the field on the wire."""
        return struct.calcsize(">" + self.code)


@dataclass(frozen=True)
class PacketDef:
    """One packet kind: name, apid, TM or TC, bench-only flag, fields, meaning."""

    name: str
    apid: int
    kind: str
    doc: str
    fields: tuple[Field, ...]
    bench_only: bool = False
    rate: str = ""
    struct_format: str = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "struct_format", ">" + "".join(f.code for f in self.fields))

    @property
    def user_data_bytes(self) -> int:
        """Bytes of the user data (fields only)."""
        return struct.calcsize(self.struct_format)

    @property
    def packet_bytes(self) -> int:
        """Bytes of the whole packet (headers, fields and, for a command, the tag)."""
        tag = TAG_BYTES if self.kind == "tc" else 0
        return PRIMARY_HEADER_BYTES + SECONDARY_HEADER_BYTES + self.user_data_bytes + tag

    def field_names(self) -> tuple[str, ...]:
        """Names of the fields in wire order."""
        return tuple(f.name for f in self.fields)


F = Field
_FLAG = "0 or 1"
_ANGLE = (-ANGLE_LIMIT_RAD, ANGLE_LIMIT_RAD)
_POS = (-POSITION_LIMIT_M, POSITION_LIMIT_M)
_TILE = (-TILE_INDEX_LIMIT, TILE_INDEX_LIMIT - 1)
TM_DEFS = (
    PacketDef("estimator_state", 0x101, "tm", "Travel and slip of one moving scan line, the slip filter's "
              "state and the stuck-risk level.", (
                  F("line_index", "u32", "", "index of the moving line in the travel stage"),
                  F("phase", "u8", "", "phase of the plan", choices=PHASES),
                  F("travel_m", "f32", "m", "estimated travel (matcher), NaN if none"),
                  F("travel_sigma_m", "f32", "m", "1-sigma of travel_m"),
                  F("travel_valid", "u8", "", f"travel_m is an estimate ({_FLAG})"),
                  F("travel_cmd_m", "f32", "m", "commanded travel (wheel odometry)"),
                  F("speed_cmd_mps", "f32", "m/s", "commanded speed"),
                  F("slip", "f32", "", "filtered slip ratio (0 rolls, 1 stuck), NaN if none"),
                  F("slip_sigma", "f32", "", "1-sigma of slip"),
                  F("slip_valid", "u8", "", f"slip is an estimate ({_FLAG})"),
                  F("slip_raw", "f32", "", "unfiltered slip of this line"),
                  F("filter_v_mps", "f32", "m/s", "slip filter state: true speed"),
                  F("filter_travel_m", "f32", "m", "slip filter state: true travel"),
                  F("filter_rejected", "u8", "", f"the filter's gate rejected this line ({_FLAG})"),
                  F("alarm_level", "u8", "", "current stuck-risk level", choices=LEVELS),
                  F("reason", "str24", "", "why travel or slip is not valid ('' if valid)"),
              ), rate=f"one per moving scan line ({LINES_PER_S} Hz)"),
    PacketDef("alarm_event", 0x102, "tm", "A change of stuck-risk level (raised or cleared); the packet time "
              "is the onboard time of the change.", (
                  F("alarm_id", "u16", "", "number of the change, from 0 in a run (what ack_alarm names)"),
                  F("level", "u8", "", "new level", choices=LEVELS),
                  F("previous_level", "u8", "", "level before the change", choices=LEVELS),
                  F("value", "f32", "", "slip ratio that caused the change"),
                  F("threshold", "f32", "",
                    "threshold crossed (raising: the level's; clearing: it minus the hysteresis)"),
                  F("sigma", "f32", "", "1-sigma of value"),
                  F("persist_s", "f32", "s", "persistence the condition had to hold"),
              ), rate="on each change"),
    PacketDef("attitude", 0x103, "tm", "Attitude of the rover, LRF tilt angle and estimated position at a "
              "scan line's time.", (
                  F("roll_rad", "f32", "rad", "roll (about Y)", bounds=_ANGLE),
                  F("pitch_rad", "f32", "rad", "pitch (about X)", bounds=_ANGLE),
                  F("yaw_rad", "f32", "rad", "yaw (about Z)", bounds=_ANGLE),
                  F("tilt_rad", "f32", "rad", "LRF tilt angle from the downward vertical", bounds=_ANGLE),
                  F("x_m", "f32", "m", "estimated position X (right)", bounds=_POS),
                  F("y_m", "f32", "m", "estimated position Y (forward)", bounds=_POS),
                  F("z_m", "f32", "m", "estimated position Z (up)", bounds=_POS),
                  F("attitude_changed", "u8", "", f"attitude spread over the line above threshold ({_FLAG})"),
              ), rate=f"one per processed scan line ({LINES_PER_S} Hz)"),
    PacketDef("scan_lines", 0x104, "tm", "Scan-line accounting since the start of the run.", (
                  F("received", "u32", "", "lines decoded from the LRF"),
                  F("accepted", "u32", "", "lines given to the pipeline (in a sweep)"),
                  F("processed", "u32", "", "lines the pipeline turned into results"),
                  F("rejected_outside_sweeps", "u32", "",
                     "rejected: outside the reference and moving sweep"),
                  F("rejected_dropped", "u32", "",
                    "rejected: dropped by the pipeline (early, overflow, at flush)"),
                  F("rejected_scanning_off", "u32", "", "rejected: scanning stopped by command"),
                  F("lost", "u32", "", "lines missing between received ones (device time gaps)"),
                  F("out_of_order", "u32", "", "lines older than the previous one"),
                  F("last_reject_reason", "str24", "", "the reason with the most rejections so far"),
              ), rate="1 Hz and with each processed line"),
    PacketDef("reconstruction_tile", 0x105, "tm", f"A {TILE_CELLS}x{TILE_CELLS} tile of the reconstructed "
              "height map (highest point per cell) for the terrain view.", (
                  F("phase", "u8", "", "sweep the points come from", choices=PHASES),
                  F("tile_ix", "i16", "", "tile column: origin_x_m = tile_ix * TILE_CELLS * cell_m",
                    bounds=_TILE),
                  F("tile_iy", "i16", "", "tile row: origin_y_m = tile_iy * TILE_CELLS * cell_m",
                    bounds=_TILE),
                  F("cell_m", "f32", "m", "cell size", bounds=CELL_M_RANGE),
                  F("heights_mm", "i16", "mm", "cell heights (Z), row-major x fastest; -32768 if empty",
                    count=TILE_CELLS * TILE_CELLS),
              ), rate=f"each tile changed by a line, at most {LINES_PER_S} per second"),
    PacketDef("scan_profile", 0x106, "tm", "The latest processed scan line: compensated points in the "
              "start-level frame (X right, Y forward, Z up), evenly subsampled.", (
                  F("n_points", "u8", "", "points used", bounds=(0, PROFILE_POINTS)),
                  F("x_mm", "i16", "mm", "X of each point; -32768 unused", count=PROFILE_POINTS),
                  F("y_mm", "i16", "mm", "Y of each point; -32768 unused", count=PROFILE_POINTS),
                  F("z_mm", "i16", "mm", "Z of each point; -32768 unused", count=PROFILE_POINTS),
              ), rate=f"one per processed scan line ({LINES_PER_S} Hz)"),
    PacketDef("device_health", 0x107, "tm", "Device and link health, counters of the onboard program.", (
                  F("samples", "u32", "", "CAN samples decoded (attitude, tilt, wheels)"),
                  F("device_errors", "u32", "", "driver reads that raised a device error"),
                  F("can_frames", "u32", "", "CAN frames received"),
                  F("can_bad_frames", "u32", "", "CAN frames that did not decode"),
                  F("can_reconnects", "u32", "", "CAN port reconnects"),
                  F("lrf_checksum_errors", "u32", "", "SCIP checksum/framing errors"),
                  F("lrf_reconnects", "u32", "", "LRF reconnects"),
                  F("packets_sent", "u32", "", "telemetry packets sent before this one"),
                  F("send_errors", "u32", "", "telemetry packets that could not be sent"),
                  F("commands_accepted", "u32", "", "commands executed"),
                  F("commands_rejected", "u32", "", "commands refused (any reason)"),
                  F("commands_refused_auth", "u32", "",
                    "refused: bad tag, unknown key id or a source not allowed"),
                  F("commands_refused_replay", "u32", "", "refused: old sequence or beyond the window"),
                  F("commands_refused_malformed", "u32", "",
                    "refused: truncated, bad length, malformed, unknown apid or command"),
                  F("wheels_stopped", "u8", "", f"wheels held stopped by command ({_FLAG})"),
                  F("scanning", "u8", "", f"scan lines are being used ({_FLAG})"),
                  F("faults", "u32", "", "faults seen so far (each occurrence of each kind)"),
                  F("last_fault", "str24", "", "the kind of the fault seen last ('' before any)"),
                  F("lines_emitted", "u32", "", "LRF lines the sensor sent (used + rejected + lost)"),
                  F("lines_used", "u32", "", "LRF lines kept as results so far"),
                  F("lines_rejected", "u32", "", "LRF lines that arrived and were not used (any reason)"),
              ), rate="1 Hz"),
    PacketDef("command_reply", 0x108, "tm", "The onboard's answer to one command: accepted (executed) or "
              "rejected with the reason.", (
                  F("command_apid", "u16", "", "apid of the command answered (0 if unreadable)"),
                  F("cmd_seq", "u32", "", "sequence number of the command (0 if unreadable)"),
                  F("accepted", "u8", "", f"the command was executed ({_FLAG})"),
                  F("reason", "u8", "", "why it was rejected", choices=REJECT_REASONS),
                  F("rejected_total", "u32", "", "commands rejected so far"),
                  F("detail", "str32", "", "text of the reason"),
              ), rate="one per command received"),
    PacketDef("status", 0x109, "tm", "The onboard's heartbeat: who is talking (boot id), the plan's phase, "
              "the wheel and scanning switches and how long ago each device delivered data. Sent by its own "
              "thread on the onboard's monotonic clock, in every phase, however busy the main loop.", (
                  F("boot_id", "u32", "", "random number of this start of the onboard program (a new one: "
                    "it restarted)"),
                  F("uptime_s", "f32", "s", "onboard seconds since the program started"),
                  F("phase", "u8", "", "phase of the plan", choices=PHASES),
                  F("wheels_stopped", "u8", "", f"wheels held stopped by command ({_FLAG})"),
                  F("scanning", "u8", "", f"scan lines are being used ({_FLAG})"),
                  F("lrf_age_s", "f32", "s", "onboard seconds since the LRF delivered a line (NaN: never)"),
                  F("amu_age_s", "f32", "s", "onboard seconds since the AMU delivered a sample (NaN: never)"),
                  F("motors_age_s", "f32", "s",
                    "onboard seconds since the CAN adapter delivered a motor status (NaN: never)"),
                  F("busy_s", "f32", "s", "onboard seconds the main loop has spent in its current pass"),
              ), rate="1 Hz of the onboard's monotonic clock"),
    PacketDef("alarm_acks", 0x10A, "tm", "The acknowledgements the rover holds, from any ground tool: "
              f"one bit for each of the latest {ACK_WINDOW} alarm changes, so every tool on the downlink "
              "shows the same alarms acknowledged. Added after the first recordings: a recording without "
              "it replays as before (each tool then shows its own acknowledgements only).", (
                  F("first_id", "u16", "", f"alarm_event.alarm_id of bit 0 (ids count modulo {ALARM_IDS})"),
                  F("count", "u8", "", "alarm changes in the window: first_id .. first_id + count - 1 "
                    "(0: none sent yet)", bounds=(0, ACK_WINDOW)),
                  F("acked", "u32", "", "bit i set: the change first_id + i is acknowledged"),
              ), rate="1 Hz with the counters and after each accepted ack_alarm"),
    PacketDef("sim_truth", 0x181, "tm", "Bench only: the simulator's ground truth.", (
                  F("true_slip", "f32", "", "true slip ratio of the wheels"),
                  F("true_travel_m", "f32", "m", "true travel along the track"),
                  F("x_m", "f32", "m", "true position X", bounds=_POS),
                  F("y_m", "f32", "m", "true position Y", bounds=_POS),
                  F("z_m", "f32", "m", "true position Z", bounds=_POS),
                  F("roll_rad", "f32", "rad", "true roll", bounds=_ANGLE),
                  F("pitch_rad", "f32", "rad", "true pitch", bounds=_ANGLE),
                  F("yaw_rad", "f32", "rad", "true yaw", bounds=_ANGLE),
              ), bench_only=True, rate="10 Hz of simulated time"),
    PacketDef("scenario_progress", 0x182, "tm", "Bench only: progress of the scenario run.", (
                  F("scenario", "str32", "", "scenario name"),
                  F("state", "u8", "", "run state", choices=SCENARIO_STATES),
                  F("elapsed_s", "f32", "s", "simulated time elapsed"),
                  F("duration_s", "f32", "s", "planned duration"),
              ), bench_only=True, rate="1 Hz"),
    PacketDef("scenario_verdict", 0x183, "tm", "Bench only: the scenario's verdict (after judging).", (
                  F("scenario", "str32", "", "scenario name"),
                  F("passed", "u8", "", f"every criterion passed ({_FLAG})"),
                  F("criteria", "u16", "", "criteria judged"),
                  F("failed", "u16", "", "criteria failed"),
              ), bench_only=True, rate="once at the end"),
    PacketDef("scenario_criterion", 0x184, "tm", "Bench only: one judged criterion of the verdict.", (
                  F("index", "u16", "", "criterion number, from 0"),
                  F("passed", "u8", "", f"the criterion passed ({_FLAG})"),
                  F("measured", "f64", "", "measured value (NaN if none)"),
                  F("text", "str96", "", "the criterion's text (its failure message)"),
              ), bench_only=True, rate="once per criterion at the end"),
)
TC_DEFS = (
    PacketDef("ack_alarm", 0x1C1, "tc", "Acknowledge an alarm (its alarm_id) or all of them.", (
        F("alarm_id", "u16", "", f"alarm_event.alarm_id, or {ALL_ALARMS} (0xFFFF) for all"),
    )),
    PacketDef("stop_wheels", 0x1C2, "tc", "Stop the wheels and hold them stopped until resume.", ()),
    PacketDef("resume", 0x1C3, "tc", "Release a stop_wheels: the plan's wheel speed again.", ()),
    PacketDef("set_scanning", 0x1C4, "tc", "Start (1) or stop (0) using scan lines.", (
        F("on", "u8", "", f"scanning on ({_FLAG})"),
    )),
    PacketDef("new_reference", 0x1C5, "tc", "Take a new reference: the next lines rebuild the reference "
              "map from the current position.", ()),
)
PACKETS = MappingProxyType({d.name: d for d in (*TM_DEFS, *TC_DEFS)})
"""Every packet kind by name."""
BY_APID = MappingProxyType({d.apid: d for d in (*TM_DEFS, *TC_DEFS)})
"""Every packet kind by apid."""
BENCH_ONLY = frozenset(d.name for d in TM_DEFS if d.bench_only)
"""Names of the bench-only kinds."""
