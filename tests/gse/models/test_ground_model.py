"""The ground model: real encoded packets in, models out; bad packets counted, never raised."""

import pytest

from estimator.protocols.telemetry.examples import pkt
from gse.models.alarms import AlarmState
from gse.models.ground import GroundModel


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


@pytest.fixture
def ground():
    return GroundModel(Clock())


def test_state_and_alarm_events_reach_the_store_and_the_alarm_model(ground):
    ground.ingest(pkt("estimator_state", 10.0, slip=0.2, slip_sigma=0.03))
    ground.ingest(pkt("alarm_event", 10.5, alarm_id=7, level=1, value=0.31, threshold=0.3, sigma=0.02))
    ground.ingest(pkt("estimator_state", 11.0, slip=0.33, alarm_level=1))
    (alarm,) = ground.alarms.shown()
    assert (alarm.level, alarm.value, alarm.threshold, alarm.since_t_s, alarm.rover_id) == (
        1, pytest.approx(0.31), pytest.approx(0.3), 10.5, 7)
    assert alarm.persistence_s() == pytest.approx(0.5)
    assert list(ground.store.rover["state"].t()) == [10.0, 11.0]
    assert ground.level_name() == "caution" and ground.level.since_s() == pytest.approx(0.5)
    assert ground.counters.received == {"estimator_state": 2, "alarm_event": 1}


def test_the_state_level_clears_and_the_alarm_latches(ground):
    ground.ingest(pkt("alarm_event", 1.0, level=2, value=0.55, threshold=0.5))
    ground.ingest(pkt("estimator_state", 3.0, slip=0.1, alarm_level=0))
    assert {a.state for a in ground.alarms.shown()} == {AlarmState.RTN_UNACK}


def test_bench_truth_is_kept_apart(ground):
    ground.ingest(pkt("sim_truth", 2.0, true_slip=0.4) + pkt("estimator_state", 2.0, slip=0.38))
    assert len(ground.store.bench["truth"]) == 1 and "truth" not in ground.store.rover
    assert ground.store.bench["truth"].bench_only


@pytest.mark.parametrize("damage, kind, reason", [
    (lambda b: b[:9], "estimator_state", "truncated"),
    (lambda b: b[:3], "unreadable", "truncated"),
    (lambda b: bytes([b[0] & 0xF8 | 0x07, 0x55]) + b[2:], "unknown apid 0x755", "unknown_apid"),
    (lambda b: b + b"\x00", "unreadable", "truncated"),
    (lambda b: bytes([b[0] & 0x1F | 0xE0]) + b[1:], "estimator_state", "malformed"),
])
def test_damaged_packets_are_counted_by_kind_and_reason(ground, damage, kind, reason):
    good = pkt("estimator_state", 1.0)
    ground.ingest(damage(good))
    assert ground.counters.rejected[kind] == 1
    assert ground.counters.reasons[reason] == 1
    assert ground.counters.last_error.startswith(kind)
    ground.ingest(good)                      # the link goes on
    assert ground.counters.received["estimator_state"] >= 1


def test_a_datagram_with_damage_keeps_the_packets_before_it(ground):
    data = pkt("attitude", 1.0, x_m=0.1) + pkt("attitude", 1.05, x_m=0.2) + b"\x09\x99garbage"
    assert len(ground.ingest(data)) == 2
    assert ground.counters.total_rejected == 1 and ground.terrain.track[-1] == pytest.approx((0.2, 0.0))


def test_stale_rises_when_the_rover_falls_silent(ground):
    ground.ingest(pkt("estimator_state", 1.0))
    ground.now.t = 2.5
    ground.tick()
    assert ground.alarms.stale
    ground.ingest(pkt("sim_truth", 1.1))      # bench data does not make the rover fresh
    assert ground.alarms.stale
    ground.ingest(pkt("device_health", 1.2))
    assert not ground.alarms.stale and ground.health["scanning"] == 1


def test_tiles_profile_replies_and_scenario(ground):
    heights = [-32768] * 256
    heights[17] = 120
    ground.ingest(pkt("reconstruction_tile", 1.0, tile_ix=-1, tile_iy=2, cell_m=0.02, heights_mm=heights))
    grid, extent = ground.terrain.height_map()
    assert grid.shape == (16, 16) and grid[1, 1] == pytest.approx(0.12)
    assert extent[:2] == pytest.approx((-0.32, 0.64))
    ground.ingest(pkt("reconstruction_tile", 1.0, cell_m=0.05))
    assert ground.counters.reasons["bad_tile"] == 1
    ground.ingest(pkt("command_reply", 2.0, accepted=0, reason=1, detail="tag does not match"))
    assert ground.commands.rejected[0]["reason"] == "bad_tag"
    ground.ingest(pkt("scenario_progress", 3.0, state=3))
    ground.ingest(pkt("scenario_criterion", 3.0, index=0, passed=0, measured=1.4, text="warning within 1 s"))
    ground.ingest(pkt("scenario_verdict", 3.0, passed=0, criteria=1, failed=1))
    assert ground.scenario.state == "done" and ground.scenario.verdict["passed"] is False
    assert ground.scenario.criteria[0]["measured"] == pytest.approx(1.4)


def test_travel_sums_the_per_line_increments_and_restarts_with_a_new_run(ground):
    for i in range(10):
        ground.ingest(pkt("estimator_state", 1.0 + i / 20, line_index=i, travel_m=0.002, travel_cmd_m=0.003,
                          travel_valid=int(i != 4)))
    st = ground.store.rover["state"]
    assert st.column("travel_sum_m")[-1] == pytest.approx(0.018)
    assert st.column("travel_cmd_sum_m")[-1] == pytest.approx(0.030)
    ground.ingest(pkt("estimator_state", 9.0, line_index=0, travel_m=0.002, travel_cmd_m=0.003))
    assert st.column("travel_cmd_sum_m")[-1] == pytest.approx(0.003)


def test_packets_lost_on_the_link_are_counted_from_the_sequence_counts(ground):
    for seq in (16380, 16381, 16383, 1, 2, 5):       # wraps at 16384: 16382, 0, 3 and 4 are missing
        ground.ingest(pkt("attitude", 1.0, seq=seq))
    assert ground.counters.missing["attitude"] == 4
    ground.ingest(pkt("scan_lines", 1.0, seq=9) + pkt("scan_lines", 1.0, seq=3))   # restarted sender
    assert ground.counters.missing["scan_lines"] == 0


def test_a_packet_that_decodes_but_cannot_be_used_is_counted_not_raised(ground):
    ground.ingest(pkt("command_reply", 1.0, command_apid=0x7FF, reason=99))   # unknown apid and reason
    reply = ground.commands.replies[-1]
    assert (reply["command"], reply["reason"]) == ("apid 0x7FF", "99")
    ground.store.rover["state"].fields = ("nope",)                            # a handler that fails
    ground.ingest(pkt("estimator_state", 2.0))
    assert ground.counters.reasons["unusable"] == 1 and ground.counters.rejected["estimator_state"] == 1
