"""The telemetry link end to end: `rover-bench run` with a plain UDP client listening and sending
commands, then `rover-onboard --replay` on the run's recording; the same slip_ramp HIL run shows the
run's alarms are the onboard's, judged against the truth (one HIL run of slip_ramp serves them all)."""

from __future__ import annotations

import contextlib
import json
import math
import signal
import subprocess
import time

import numpy as np
import pytest

from bench.hil.onboard_config import onboard_tables, to_toml
from estimator.protocols import recording as rc
from estimator.protocols import telemetry as tm
from tests.devices import udp_listener
from tests.pace import SLIP_SPEED, check_pace
from tests.processes import child, devices, script, wait_for_file

pytestmark = pytest.mark.paced

SLIP_FIELDS = ("t_s", "level", "value", "threshold")


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    out = tmp_path_factory.mktemp("tm") / "run"
    with udp_listener() as ground:
        cmd = [script("rover-bench"), "run", "slip_ramp", "--speed", f"{SLIP_SPEED:g}",
               "--out", str(out), "--telemetry-to", ground.address]
        with child(cmd, how=signal.SIGKILL, stdout=subprocess.PIPE, stderr=subprocess.STDOUT) as proc:
            wait_for_file(out / "onboard" / "endpoints.json", 90, proc)
            key = tm.parse_key((out / "onboard" / "command.key").read_text())
            endpoints = json.loads((out / "endpoints.json").read_text())  # the run's relay, recorded
            host, _, port = endpoints["command"].rpartition(":")
            up = (host, int(port))
            sent = [tm.encode_command("ack_alarm", 1, bytes(32), {"alarm_id": tm.ALL_ALARMS}),
                    tm.encode_command("ack_alarm", 10, key, {"alarm_id": tm.ALL_ALARMS}),
                    tm.encode_command("ack_alarm", 5, key, {"alarm_id": tm.ALL_ALARMS})]
            for raw in sent:
                ground.sock.sendto(raw, up)
                time.sleep(0.2)
            log, _ = proc.communicate(timeout=240)
    summary = json.loads((out / "onboard" / "summary.json").read_text())
    return {"out": out, "datagrams": ground.datagrams, "summary": summary,
            "log": log.decode(errors="replace")}


@pytest.mark.slow
def test_packets_arrive_decode_and_carry_device_time(live):
    packets = [tm.decode_packet(d) for d in live["datagrams"]]
    kinds = {p.name for p in packets}
    assert {"estimator_state", "attitude", "scan_lines", "device_health", "alarm_event", "sim_truth",
            "scenario_progress", "scenario_verdict", "command_reply"} <= kinds, kinds
    rover = [p for p in packets if not p.bench_only]
    assert all(math.isfinite(p.t_s) and p.t_s >= 0 for p in rover)
    for name in ("attitude", "estimator_state"):
        times = [p.t_s for p in rover if p.name == name]
        assert np.all(np.diff(times) > 0), name


@pytest.mark.slow
def test_alarm_packets_are_the_onboard_alarms(live):
    got = [p for p in map(tm.decode_packet, live["datagrams"]) if p.name == "alarm_event"]
    want = live["summary"]["slip"]["alarms"]
    assert len(want) >= 2 and len(got) == len(want)
    for p, a in zip(got, want, strict=True):
        assert tm.LEVELS[p["level"]] == a["level"]
        assert p.t_s == pytest.approx(a["t_s"], abs=1e-6)
        assert p["value"] == pytest.approx(a["value"], rel=1e-6)
        assert p["threshold"] == pytest.approx(a["threshold"], rel=1e-6)


@pytest.mark.slow
def test_bad_tag_and_old_sequence_are_refused_on_both_sides(live):
    replies = [p for p in map(tm.decode_packet, live["datagrams"]) if p.name == "command_reply"]
    assert [(p["cmd_seq"], p["accepted"], tm.REJECT_REASONS[p["reason"]]) for p in replies] == [
        (1, 0, "bad_tag"), (10, 1, "none"), (5, 0, "old_sequence")]
    assert replies[-1]["rejected_total"] == 2
    tel = live["summary"]["telemetry"]
    assert tel["commands_rejected"] == 2 and tel["commands_accepted"] == 1
    assert tel["commands_rejected_by_reason"] == {"bad_tag": 1, "old_sequence": 1}


@pytest.mark.slow
def test_recording_has_every_channel(live):
    rec = rc.read_recording(live["out"] / "recording.mcap")
    assert rec.complete and not rec.damaged
    counts = rec.counts()
    assert [tm.peek_command(m.data)[1] for m in rec.topic(rc.COMMANDS)] == [1, 10, 5]
    for topic in (rc.TELEMETRY, rc.TRUTH, rc.BENCH, "/raw/lrf/from_device", "/raw/can/from_device",
                  "/raw/lrf/to_device", "/raw/can/to_device"):
        assert counts.get(topic, 0) > 0, topic


@pytest.mark.slow
def test_replay_gives_the_live_results(live, tmp_path):
    rover_onboard = script("rover-onboard")
    run = subprocess.run([rover_onboard, "--replay", str(live["out"] / "recording.mcap"), "--out",
                          str(tmp_path)], capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr[-2000:]
    replay = json.loads((tmp_path / "summary.json").read_text())
    assert replay["replay"]["complete"]
    live_s = live["summary"]
    assert live_s["stopped_by"] == replay["stopped_by"] == "plan"
    assert replay["lines_processed"] == live_s["lines_processed"]
    # the same alarms (bit for bit in every run measured; 1e-12 leaves room for a platform's libm)
    alarms, live_alarms = replay["slip"]["alarms"], live_s["slip"]["alarms"]
    assert [sorted(a) for a in alarms] == [sorted(a) for a in live_alarms]
    for a, b in zip(alarms, live_alarms, strict=True):
        for key, value in a.items():
            assert value == (pytest.approx(b[key], rel=1e-12) if isinstance(value, float) else b[key]), key
    live_npz = live["out"] / "onboard" / "travel_moving.npz"
    with np.load(live_npz) as a, np.load(tmp_path / "travel_moving.npz") as b:
        for name in ("t_s", "d_m", "sigma_m", "slip", "slip_sigma", "alarm_t_s", "alarm_level"):
            np.testing.assert_allclose(a[name], b[name], rtol=1e-12, atol=0, err_msg=name)

@pytest.mark.slow
def test_replay_of_a_truncated_recording_stops_at_the_damage(live, tmp_path):
    data = (live["out"] / "recording.mcap").read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 3])
    rover_onboard = script("rover-onboard")
    run = subprocess.run([rover_onboard, "--replay", str(cut), "--out", str(tmp_path / "rp")],
                         capture_output=True, text=True, timeout=240)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "damaged" in run.stderr
    replay = json.loads((tmp_path / "rp" / "summary.json").read_text())
    assert replay["replay"]["damaged"] and not replay["replay"]["complete"]
    live_lines = sum(live["summary"]["lines_processed"].values())
    assert 0 < sum(replay["lines_processed"].values()) < live_lines
    alarms = [[a[k] for k in SLIP_FIELDS] for a in replay["slip"]["alarms"]]
    assert alarms == [[a[k] for k in SLIP_FIELDS] for a in live["summary"]["slip"]["alarms"]][:len(alarms)]


@pytest.mark.slow
def test_every_placed_line_reaches_the_ground_and_the_map_stays_on_it(live):
    """The onboard holds each moving line 0.5 s to place it by the matcher's positions around it: still
    every processed line reaches the ground client, in time order, and the judged HIL map under slip
    lies within 20 mm of the true surface."""
    profiles = [p for p in map(tm.decode_packet, live["datagrams"]) if p.name == "scan_profile"]
    assert len(profiles) == sum(live["summary"]["lines_processed"].values())
    assert np.all(np.diff([p.t_s for p in profiles]) > 0)
    metrics = json.loads((live["out"] / "result.json").read_text())["metrics"]
    assert metrics["lines_lost"] == 0
    assert metrics["compensated_truth_error_mm"] <= 20.0


@pytest.mark.slow
def test_slip_ramp_alarms_come_from_the_onboard_and_are_judged(live):
    from estimator.onboard.slip_stage import load_records
    from estimator.slip.alarms import AlarmConfig
    from scenarios.format.loader import load_scenario
    from scenarios.judging.slip_events import false_alarms, truth_from_log

    assert load_scenario("slip_ramp").mode == "hil"
    hil = json.loads((live["out"] / "result.json").read_text())["metrics"]
    check_pace(hil, SLIP_SPEED)
    assert hil["onboard_stopped_by"] == "plan"
    for name in ("slip_rmse", "warning_delay_s", "stuck_delay_s", "false_alarms", "travel_rmse_mm"):
        assert name in hil
    assert hil["slip_valid_fraction"] > 0.9
    levels = [a["level"] for a in live["summary"]["slip"]["alarms"]]
    assert "stuck" in levels and levels[0] in ("caution", "warning", "stuck"), levels  # noise may clear one
    order = ["none", "caution", "warning", "stuck"]
    prev = "none"
    for a in live["summary"]["slip"]["alarms"]:
        if order.index(a["level"]) > order.index(prev):  # a rise: at its threshold, within the band
            assert a["value"] >= a["threshold"] - 0.05 and a["sigma"] > 0
        prev = a["level"]
    records = load_records(live["out"] / "onboard")
    # the verdict counts the onboard's own alarms: recounted here from its records and the truth log
    # (a false caution at this speed is measured and reported in the README, not assumed away)
    with np.load(live["out"] / "truth.npz") as truth:
        rover = {k: truth[f"rover/{k}"] for k in ("t", "slip_profile", "commanded_m")}
    alarms = [a for r in records for a in r.alarms]
    assert hil["false_alarms"] == false_alarms(alarms, truth_from_log(rover), AlarmConfig())
    assert len(records) == hil["moving_lines"]
    assert all(0.0 <= r.slip.slip <= 1.0 for r in records if r.slip.valid)
    assert all(r.travel.reason for r in records if not r.travel.valid)


@pytest.mark.slow
def test_an_onboard_restarted_with_the_runs_key_refuses_every_recorded_command(live, tmp_path):
    """The run's recording holds every command on its /commands channel; an onboard started again with the
    run's key and its kept window (OUT/onboard/replay_window.json) refuses each: the authentic ones as old."""
    out = live["out"]
    recorded = [m.data for m in rc.read_recording(out / "recording.mcap").topic(rc.COMMANDS)]
    assert len(recorded) == 3
    with contextlib.ExitStack() as stack:
        ground = stack.enter_context(udp_listener())
        _, endpoints = stack.enter_context(devices("--scenario", "ramp_pitch"))
        telemetry = {"send_to": [ground.address], "command_port": 0, "tiles": False,
                     "key_file": str(out / "onboard" / "command.key"),
                     "replay_state_file": str(out / "onboard" / "replay_window.json")}
        config = tmp_path / "onboard.toml"
        tables = onboard_tables(endpoints, tmp_path / "again", wheels=tuple(endpoints["wheels"]),
                                plan=endpoints["plan"], estimator={}, extra={"telemetry": telemetry})
        config.write_text(to_toml(tables), encoding="utf-8")
        onboard = stack.enter_context(child([script("rover-onboard"), "--config", str(config)],
                                            stderr=subprocess.DEVNULL))
        wait_for_file(tmp_path / "again" / "endpoints.json", 90, onboard)
        where = json.loads((tmp_path / "again" / "endpoints.json").read_text())["command"]
        host, _, port = where.rpartition(":")
        for raw in recorded:
            ground.sock.sendto(raw, (host, int(port)))
            time.sleep(0.1)
        end = time.monotonic() + 60
        while time.monotonic() < end:
            replies = [p for p in map(tm.decode_packet, list(ground.datagrams)) if p.name == "command_reply"]
            if len(replies) >= len(recorded):
                break
            time.sleep(0.1)
    assert [(p["cmd_seq"], p["accepted"], tm.REJECT_REASONS[p["reason"]]) for p in replies] == [
        (1, 0, "bad_tag"), (10, 0, "old_sequence"), (5, 0, "old_sequence")]
