"""Every line accounted for, over fake drivers that misbehave as the wire can: lines lost, duplicated,
repeated (a stuck mirror), speckled with no-echo codes, replies rejected by the driver, an AMU stuck or
spiking or rebooted, a clock that jumps. For each: emitted = used + sum(rejected) + lost, exactly, the
reason named, and no line over flagged attitude used. The fakes' device time drives the onboard clock."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from estimator.onboard.app import OnboardApp
from estimator.onboard.data_checks import AMU_RESTART_S, STUCK_S
from estimator.onboard.watchdog import device_watches
from estimator.protocols.samples import AttitudeSample, ScanLine
from tests.estimator.onboard.test_onboard import FakeCan, FakeLrf, MotorSim, _cfg

START_S = 100.0


class WireStats(dict):
    """FakeLrf's counters with the unusable replies by reason, as ScipDriverStats gives them."""

    def __init__(self) -> None:
        super().__init__(lines=0)
        self.rejects: dict[str, int] = {}

    def wire_rejects(self) -> dict[str, int]:
        return dict(self.rejects)


class WireLrf(FakeLrf):
    """FakeLrf whose line k (from 0) is changed by ``plan[k]``: drop, dup, repeat, speckle, or a wire reject
    (``reject:<reason>``: the driver got the reply and dropped it)."""

    def __init__(self, motor: MotorSim, plan: dict[int, str],
                 shift: tuple[float, float] | None = None) -> None:
        super().__init__(motor)
        self.plan, self.k, self.previous = plan, 0, None
        self.shift = shift
        self.stats = WireStats()

    def poll(self) -> list[ScanLine]:
        out = []
        for line in super().poll():
            action, self.k = self.plan.get(self.k, ""), self.k + 1
            if self.shift is not None and line.t_s >= self.shift[0]:
                line = dataclasses.replace(line, t_s=line.t_s + self.shift[1])
            if action == "drop":
                continue
            if action.startswith("reject:"):
                reason = action.split(":", 1)[1]
                self.stats.rejects[reason] = self.stats.rejects.get(reason, 0) + 1
                continue
            if action == "repeat" and self.previous is not None:
                line = dataclasses.replace(line, ranges_mm=self.previous.ranges_mm.copy())
            if action == "speckle":
                ranges = np.array(line.ranges_mm)
                ranges[::3] = 1  # no echo on every third step: rain
                line = dataclasses.replace(line, ranges_mm=ranges)
            out.append(line)
            if action == "dup":
                out.append(line)
            self.previous = line
        return out


def _app(tmp_path, lrf, can, motor: MotorSim, watched: bool = False) -> OnboardApp:
    app = OnboardApp(_cfg(tmp_path), lrf, can)
    app.monotonic = lambda: START_S + motor.t_s
    app.started_s = START_S
    if watched:
        app.watches = device_watches(app.cfg, "slcan:test", app.monotonic)
    return app


def assert_accounted(summary: dict) -> dict:
    """The invariant, exactly, with no line in no bucket; the accounting returned."""
    acc = summary["line_accounting"]
    assert set(acc) == {"emitted", "used", "lost", "lost_across_reopen", "received", "rejected"}, acc
    assert 0 <= acc["lost_across_reopen"] <= acc["lost"]
    assert acc["emitted"] == acc["used"] + sum(acc["rejected"].values()) + acc["lost"], acc
    assert "unaccounted" not in acc["rejected"], acc
    assert acc["used"] == sum(summary["lines_processed"].values())
    assert acc["lost"] == summary["lines_lost"]
    return acc


def _kinds(summary: dict) -> dict[str, dict]:
    return {f["kind"]: f for f in summary["faults"]}


def test_a_clean_run_accounts_for_every_line_and_sees_no_fault(tmp_path):
    motor = MotorSim()
    summary = _app(tmp_path, WireLrf(motor, {}), FakeCan(motor), motor).run()
    acc = assert_accounted(summary)
    assert acc["lost"] == 0 and set(acc["rejected"]) == {"outside_sweeps"}
    assert summary["faults"] == []
    assert summary["started_monotonic_s"] == START_S, "the onboard times' origin on the host's clock"


# lines 30..: the reference sweep (it runs from about 0.2 s to 5.2 s of device time)
WIRE_CASES = {
    "lost": ({40: "drop", 41: "drop", 60: "drop"}, {}, 3),
    "duplicate": ({40: "dup", 50: "dup"}, {"duplicate": 2}, 0),
    "stuck_mirror": ({40: "repeat", 41: "repeat", 42: "repeat"}, {"repeated_scan": 3}, 0),
    "no_echo_burst": ({40: "speckle", 41: "speckle"}, {"no_echo": 2}, 0),
    "wire_rejects": ({40: "reject:checksum", 41: "reject:unstable", 42: "drop", 50: "reject:undecodable",
                      51: "reject:truncated"}, {"checksum": 1, "unstable": 1, "undecodable": 1,
                                                "truncated": 1}, 1),
}


@pytest.mark.parametrize("case", list(WIRE_CASES))
def test_bad_lines_of_each_kind_are_rejected_by_reason_or_lost(tmp_path, case):
    plan, reasons, lost = WIRE_CASES[case]
    motor = MotorSim()
    summary = _app(tmp_path, WireLrf(motor, plan), FakeCan(motor), motor).run()
    acc = assert_accounted(summary)
    assert summary["plan_done"]
    assert acc["lost"] == lost
    for reason, n in reasons.items():
        assert acc["rejected"].get(reason) == n, acc
    kinds = _kinds(summary)
    for reason, n in reasons.items():
        kind = reason if reason in ("duplicate", "repeated_scan", "no_echo") else f"lrf_{reason}"
        assert kinds[kind]["count"] == n and kinds[kind]["device"] == "lrf", summary["faults"]
        assert 2.0 < kinds[kind]["t_onboard_s"] <= kinds[kind]["last_onboard_s"] < 3.5
    if lost:
        assert kinds["lines_lost"]["count"] == lost


def test_a_line_that_comes_late_fills_its_lost_slot():
    from estimator.onboard.accounting import LineAccount

    account = LineAccount()
    for t in (1.0, 1.05, 1.2, 1.25):
        assert account.add(t) is None
    assert account.lost == 2
    assert account.add(1.1) is None and account.lost == 1 and account.late == 1  # late, used
    assert account.add(1.1) == "duplicate" and account.add(1.25) == "duplicate"
    account.wire({"checksum": 2})
    assert account.add(1.45) is None  # three slots skipped: two filled by the bad replies, one lost
    assert (account.lost, account.filled, account.emitted) == (2, 2, 8 + 2 + 2)
    account.restart()
    assert account.add(9.0) is None and account.lost == 2, "a stream restarted on purpose loses nothing"


class AmuCan(FakeCan):
    """FakeCan with an AMU that has noise, stuck (one value) over ``stuck``, spiking at ``spike_s``, or
    silent from ``off_s`` until its start is sent again."""

    def __init__(self, motor: MotorSim, stuck: tuple[float, float] | None = None,
                 spike_s: float | None = None, off_s: float | None = None) -> None:
        super().__init__(motor)
        self.stuck, self.spike_s, self.off_s = stuck, spike_s, off_s
        self.n, self.held = 0, None
        self.starts = 0

    def start_amu(self) -> None:
        super().start_amu()
        self.starts += 1
        if self.off_s is not None and self.motor.t_s > self.off_s:
            self.off_s = None  # the rebooted AMU answers its start

    def poll(self, timeout_s: float = 0.0) -> list:
        out = []
        for s in super().poll(timeout_s):
            if isinstance(s, AttitudeSample):
                self.n += 1
                t = s.t_s
                if self.off_s is not None and t >= self.off_s:
                    continue
                noise = 1e-4 * math.sin(1.7 * self.n)
                s = dataclasses.replace(s, roll_rad=noise, pitch_rad=-noise)
                if self.stuck is not None and self.stuck[0] <= t < self.stuck[1]:
                    self.held = self.held or s
                    s = dataclasses.replace(self.held, t_s=t)
                if self.spike_s is not None and abs(t - self.spike_s) < 0.01:
                    s = dataclasses.replace(s, roll_rad=math.radians(20.0))
            out.append(s)
        return out


def _used_times(app: OnboardApp) -> list[float]:
    return [r.t_s for rows in app.collector.rows.values() for r in rows]


def test_a_stuck_amu_is_flagged_after_its_stated_time_and_no_line_over_it_is_used(tmp_path):
    motor = MotorSim()
    app = _app(tmp_path, WireLrf(motor, {}), AmuCan(motor, stuck=(2.0, 3.0)), motor)
    summary = app.run()
    acc = assert_accounted(summary)
    stuck = summary["samples_rejected"]["amu_stuck"]
    assert stuck == pytest.approx((1.0 - STUCK_S) / 0.02, abs=2)
    assert acc["rejected"]["attitude_flagged"] >= (1.0 - STUCK_S) / 0.05 - 1
    fault = _kinds(summary)["amu_stuck"]
    assert fault["device"] == "amu" and fault["t_onboard_s"] == pytest.approx(2.0 + STUCK_S, abs=0.05)
    assert fault["last_onboard_s"] == pytest.approx(3.0, abs=0.05)
    assert not [t for t in _used_times(app) if t + 0.026 >= 2.0 + STUCK_S + 0.02 and t <= 3.0]


def test_an_amu_spike_is_rejected_and_the_lines_over_it_too(tmp_path):
    motor = MotorSim()
    app = _app(tmp_path, WireLrf(motor, {}), AmuCan(motor, spike_s=3.0), motor)
    summary = app.run()
    acc = assert_accounted(summary)
    assert summary["samples_rejected"] == {"amu_spike": 1}
    assert 1 <= acc["rejected"]["attitude_flagged"] <= 2
    assert _kinds(summary)["amu_spike"]["count"] == 1
    assert not [t for t in _used_times(app) if t - 0.02 <= 3.0 <= t + 0.026 + 0.02]
    assert "amu_step" not in _kinds(summary)


def test_a_rebooted_amu_gets_its_start_again_after_the_stated_silence(tmp_path):
    motor = MotorSim()
    can = AmuCan(motor, off_s=2.0)
    summary = _app(tmp_path, WireLrf(motor, {}), can, motor, watched=True).run()
    assert summary["plan_done"], summary["device_failure"]
    assert can.starts == 2
    fault = _kinds(summary)["amu_restarted"]
    assert fault["count"] == 1 and fault["t_onboard_s"] == pytest.approx(2.0 + AMU_RESTART_S, abs=0.05)
    assert_accounted(summary)


def test_a_clock_jumping_forward_ends_the_run_naming_it_and_its_lines_rejected(tmp_path):
    motor = MotorSim()
    summary = _app(tmp_path, WireLrf(motor, {}, shift=(3.0, 5.0)), FakeCan(motor), motor).run()
    assert summary["stopped_by"] == "device"
    assert summary["device_failure"].startswith("lrf clock jumped forward at onboard t=3.1"), summary
    acc = assert_accounted(summary)
    assert acc["rejected"]["clock_jump"] >= 1 and acc["lost"] == 0, "the jump is no gap of lost lines"
    assert _kinds(summary)["clock_jump"]["device_t_after_s"] == pytest.approx(8.0, abs=0.06)


def test_an_lrf_outage_is_lost_lines_not_a_clock_jump(tmp_path):
    motor = MotorSim()
    plan = {k: "drop" for k in range(60, 100)}  # 2 s without a line while the bus runs on
    summary = _app(tmp_path, WireLrf(motor, plan), FakeCan(motor), motor).run()
    assert summary["plan_done"]
    acc = assert_accounted(summary)
    assert acc["lost"] == 40 and "clock_jump" not in acc["rejected"]


def test_a_run_stopped_mid_sweep_accounts_for_the_lines_still_waiting(tmp_path):
    motor = MotorSim()
    app = _app(tmp_path, WireLrf(motor, {}), FakeCan(motor), motor)
    app._send(app.controller.start())
    for _ in range(150):
        app.step()
    app.stop_event.set()
    summary = app.run()
    assert summary["stopped_by"] == "signal"
    assert_accounted(summary)


def test_the_health_packet_carries_the_faults_and_the_line_totals(tmp_path):
    from estimator.onboard.ground.telemetry_out import health_counters

    motor = MotorSim()
    app = _app(tmp_path, WireLrf(motor, {40: "dup"}), FakeCan(motor), motor)
    app._send(app.controller.start())
    for _ in range(200):
        app.step()
    health = health_counters(app.status())
    acc = app.line_accounting()
    assert health["faults"] == 1 and health["last_fault"] == "duplicate"
    assert health["lines_emitted"] == acc["emitted"] and health["lines_used"] == acc["used"] > 0
    assert health["lines_rejected"] == sum(acc["rejected"].values()) >= 1
    assert acc["emitted"] == acc["used"] + sum(acc["rejected"].values()) + acc["lost"] + acc["in_flight"]


class UnpluggedCan(FakeCan):
    """FakeCan whose adapter is away over [off_s, on_s) of device time: every frame of that time is lost,
    while the LRF goes on streaming."""

    def __init__(self, motor: MotorSim, off_s: float, on_s: float) -> None:
        super().__init__(motor)
        self.off_s, self.on_s = off_s, on_s

    def poll(self, timeout_s: float = 0.0) -> list:
        return [s for s in super().poll(timeout_s) if not self.off_s <= s.t_s < self.on_s]


def test_lines_over_a_gap_in_the_can_data_are_rejected_and_never_used(tmp_path):
    motor = MotorSim()
    app = _app(tmp_path, WireLrf(motor, {}), UnpluggedCan(motor, 2.0, 3.0), motor)
    summary = app.run()
    acc = assert_accounted(summary)
    assert summary["plan_done"]
    assert acc["rejected"]["data_gap"] == pytest.approx(1.0 / 0.05, abs=1), acc  # the lines of the gap
    assert not [t for t in _used_times(app) if 2.0 - 0.03 < t < 3.0], "no line paired across the gap"
    gap = _kinds(summary)["data_gap"]
    assert gap["device"] == "can" and gap["count"] == acc["rejected"]["data_gap"]
    assert 3.0 <= gap["t_onboard_s"] <= gap["last_onboard_s"] < 3.5, "seen when the bus is back"
    after = [r for rows in app.collector.rows.values() for r in rows if r.after_gap]
    assert len(after) == 1 and after[0].t_s >= 3.0, "the first line after the gap says so"


def test_the_slip_stage_restarts_its_filter_after_a_gap():
    from estimator.slip.travel import SlipWatch, TravelConfig

    watch = SlipWatch(TravelConfig())
    first = watch.filter
    watch._fed = watch._alarms_on = True
    watch.restart()
    assert watch.filter is not first and not watch._fed and not watch._alarms_on
