"""Limit sets: the limits file's checks (naming the file, the key, the value and what is allowed), the
default set (slip levels from the interface document, the tip-over angles from the rover's dimensions and
masses), and each limit's alarm lifecycle in the ground model (raise after persistence, deadband, ack,
shelve, clear, history)."""

import math
import tomllib

import pytest

from bench.rover.build import CHASSIS_ABOVE_HUB_M, MAST_CENTRE_M, RoverBuild, hub_in_base
from bench.rover.dims import TREAD_M, WHEEL_NAMES, WHEEL_RADIUS_M
from estimator.errors import ConfigError
from estimator.protocols.telemetry import LEVEL_THRESHOLDS
from estimator.protocols.telemetry.examples import pkt
from gse.models.alarms import AlarmState
from gse.models.ground import GroundModel
from gse.models.limits import DEFAULT_FILE, load_limits


def write(tmp_path, text):
    path = tmp_path / "limits.toml"
    path.write_text(text)
    return path


def tip_over_deg():
    """The rover's static tip-over angles from the bench's rover model (rigid, wheels at their contacts)."""
    b = RoverBuild()
    parts = [(b.chassis_mass_kg, (0.0, 0.0, 0.0)), (b.mast_mass_kg, MAST_CENTRE_M),
             *((b.wheel_mass_kg, hub_in_base(w)) for w in WHEEL_NAMES)]
    mass = sum(m for m, _ in parts)
    y, z = (sum(m * p[i] for m, p in parts) / mass for i in (1, 2))
    height = z + CHASSIS_ABOVE_HUB_M + WHEEL_RADIUS_M              # above the wheels' contact plane
    front, rear = hub_in_base("FL")[1], hub_in_base("RL")[1]
    return {"roll_deg": math.degrees(math.atan2(TREAD_M / 2, height)),
            "pitch_down_deg": math.degrees(math.atan2(front - y, height)),
            "pitch_up_deg": math.degrees(math.atan2(y - rear, height))}


def test_the_default_set_reads_the_documents_slip_levels_and_the_rovers_tip_over_angles():
    s = load_limits()
    assert s.source == str(DEFAULT_FILE)
    assert s.slip.levels() == dict(LEVEL_THRESHOLDS)
    assert tomllib.loads(DEFAULT_FILE.read_text())["slip"] == {}        # read there, never copied
    for key, angle in tip_over_deg().items():
        assert getattr(s.tip_over, key) == pytest.approx(angle, abs=0.05), key
    assert [lim.name for lim in s.limits] == ["roll_deg", "pitch_deg", "lines_lost_per_s",
                                              "matched_lines_share", "packet_age_s"]
    pitch = s.limits[1]
    assert pitch.critical == pytest.approx((-0.8 * 55.9, 0.8 * 65.0))


@pytest.mark.parametrize(("text", "where", "said"), [
    ('[[limit]]\nname = "x"\nchannel = "attitude.nope"\ncaution = [0, 1]\n', "limit[0].channel",
     "'attitude.nope' is no channel; allowed: a numeric field of a rover packet"),
    ('[[limit]]\nname = "x"\nchannel = "attitude.roll_rad"\ncaution = [3, 1]\n', "limit[0].caution",
     "[3, 1]: expected low < high"),
    ('[[limit]]\nname = "x"\nchannel = "attitude.roll_rad"\ncaution = [-1, 1]\nwarning = [-0.5, 2]\n',
     "limit[0].warning", "must contain caution's"),
    ('[[limit]]\nname = "slip"\nchannel = "attitude.roll_rad"\ncaution = [-1, 1]\n', "limit[0].name",
     "'slip' is taken"),
    ('[[limit]]\nname = "x"\nchannel = "status.busy_s"\nunit = "deg"\ncaution = [-1, 1]\n', "limit[0].unit",
     "'deg' converts a channel in rad"),
    ('[[limit]]\nname = "x"\nchannel = "status.busy_s"\n', "limit[0].caution", "at least one of"),
    ('[[limit]]\nname = "x"\nchannel = "status.busy_s"\ncaution = [0, 1]\ncolour = 1\n', "limit[0].colour",
     "unknown key"),
    ('[slip]\ncaution = 0.6\n', "slip.stuck", "caution < warning < stuck"),
    ('[tip_over]\nroll_deg = 95\npitch_up_deg = 60\npitch_down_deg = 50\n', "tip_over.roll_deg",
     "95 is out of range; allowed 0 < value <= 90"),
    ('[alarm]\n', "alarm", "unknown key; valid keys: slip, tip_over, limit"),
])
def test_a_bad_limits_file_names_the_file_the_key_the_value_and_what_is_allowed(tmp_path, text, where, said):
    path = write(tmp_path, text)
    with pytest.raises(ConfigError) as exc:
        load_limits(path)
    assert f"limits file {path}: {where}: " in str(exc.value) and said in str(exc.value), str(exc.value)


def test_a_file_that_is_no_toml_is_refused_with_the_bounded_parse(tmp_path):
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_limits(write(tmp_path, "a = [" * 40 + "]" * 40))
    with pytest.raises(ConfigError, match="cannot be read"):
        load_limits(tmp_path / "missing.toml")


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def model(tmp_path):
    clock = Clock()
    g = GroundModel(clock, limits=load_limits())
    return g, clock


def feed_pitch(g, clock, t, deg):
    clock.t = t
    g.ingest(pkt("attitude", t, pitch_rad=math.radians(deg)))


def test_a_limit_raises_after_its_persistence_and_clears_past_its_deadband(tmp_path):
    g, clock = model(tmp_path)
    caution = 0.4 * 65.0                                     # nose up 26 deg
    feed_pitch(g, clock, 10.0, caution + 1.0)
    feed_pitch(g, clock, 10.3, caution + 1.0)
    assert ("pitch_deg", 1) not in g.alarms.alarms          # 0.3 s < persist_s 0.5
    feed_pitch(g, clock, 10.6, caution + 1.2)
    alarm = g.alarms.alarms[("pitch_deg", 1)]
    assert (alarm.state, alarm.name, alarm.since_t_s) == (AlarmState.UNACK, "pitch_deg caution", 10.6)
    assert alarm.value == pytest.approx(caution + 1.2) and alarm.threshold == pytest.approx(caution)
    assert g.alarms.acknowledge(("pitch_deg", 1), clock.t)
    feed_pitch(g, clock, 11.0, caution - 0.5)               # inside, but not by the 1 deg deadband
    assert alarm.active and alarm.persistence_s() == pytest.approx(0.4)
    feed_pitch(g, clock, 11.5, caution - 1.5)
    assert ("pitch_deg", 1) not in g.alarms.alarms          # cleared and acknowledged: gone to the history
    events = [(e.event, e.name) for e in g.alarms.history.entries if e.source == "pitch_deg"]
    assert events == [("raised", "pitch_deg caution"), ("acknowledged", "pitch_deg caution"),
                      ("cleared", "pitch_deg caution")]


def test_a_jump_raises_every_level_under_it_each_with_its_own_bound_and_suppresses_them(tmp_path):
    g, clock = model(tmp_path)
    for t in (1.0, 1.6):
        feed_pitch(g, clock, t, -50.0)                        # nose down past 0.8 x 55.9 = 44.7
    levels = {a.level: a for a in g.alarms.shown() if a.source == "pitch_deg"}
    assert sorted(levels) == [1, 2, 3] and levels[3].state is AlarmState.UNACK
    bounds = [levels[lv].threshold for lv in (1, 2, 3)]
    assert bounds == pytest.approx([-0.4 * 55.9, -0.6 * 55.9, -0.8 * 55.9])
    assert levels[1].state is AlarmState.SUPPRESSED and levels[2].state is AlarmState.SUPPRESSED
    g.alarms.shelve(("pitch_deg", 3), 60.0, clock.t)
    assert levels[3].state is AlarmState.SHELVED and levels[2].state is AlarmState.UNACK
    slip = [a for a in g.alarms.shown() if a.source == "slip"]
    assert slip == []                                         # the rover's alarms stay apart


def test_lines_lost_per_second_and_packet_age(tmp_path):
    g, clock = model(tmp_path)
    for i in range(60):                                       # 3 lines lost a second for 3 s
        t = 20.0 + i * 0.05
        clock.t = t
        g.ingest(pkt("scan_lines", t, received=i, lost=int(3 * (t - 20.0))))
    lost = g.alarms.alarms[("lines_lost_per_s", 1)]
    assert lost.value == pytest.approx(3.0, abs=0.5) and lost.threshold == 2.0
    assert ("lines_lost_per_s", 2) not in g.alarms.alarms
    clock.t += 6.0                                            # the rover went quiet for 6 s
    g.tick()
    age = {a.level: a for a in g.alarms.shown() if a.source == "packet_age_s"}
    assert sorted(age) == [1, 2] and age[2].value == pytest.approx(6.0)
    assert age[2].since_t_s == pytest.approx(g.alarms.last_t_s + 6.0)
    g.ingest(pkt("status", g.alarms.last_t_s + 6.0))           # it speaks again: cleared
    assert all(not a.active for a in g.alarms.alarms.values() if a.source == "packet_age_s")


def feed_lines(g, clock, t0, seconds, every, speed_mps=0.02):
    """Moving lines at 20 Hz from onboard t0 for ``seconds``, one in ``every`` with a travel estimate."""
    for i in range(round(seconds * 20)):
        t = t0 + i * 0.05
        clock.t = t
        g.ingest(pkt("estimator_state", t, line_index=i, travel_valid=int(i % every == 0),
                     speed_cmd_mps=speed_mps))


def shown_levels(g, source):
    return sorted(a.level for a in g.alarms.shown() if a.source == source and a.active)


def test_a_terrain_the_matcher_cannot_hold_raises_the_matched_share_limit_and_a_normal_one_does_not(tmp_path):
    """1 line in 25 matched (4 %, as on the bench's terrain seed 12): warning once the 5 s window is full and
    2 s have passed; 1 in 2 (50 %): none; back to every line: cleared."""
    g, clock = model(tmp_path)
    feed_lines(g, clock, 10.0, 8.0, every=2)
    assert shown_levels(g, "matched_lines_share") == []
    g, clock = model(tmp_path)
    feed_lines(g, clock, 10.0, 6.0, every=25)
    assert shown_levels(g, "matched_lines_share") == []              # 4.5 s to fill, 2 s to persist
    feed_lines(g, clock, 16.0, 2.0, every=25)
    warning = g.alarms.alarms[("matched_lines_share", 2)]
    assert warning.value == pytest.approx(0.04, abs=0.01) and warning.threshold == 0.1
    feed_lines(g, clock, 18.0, 6.0, every=1)
    assert shown_levels(g, "matched_lines_share") == []


def test_the_matched_share_counts_moving_lines_only_and_waits_for_a_full_window(tmp_path):
    """Lines while the wheels stand do not count, and after a stand longer than the window it fills again."""
    g, clock = model(tmp_path)
    feed_lines(g, clock, 10.0, 20.0, every=25, speed_mps=0.0)      # standing: no slip to observe
    assert ("matched_lines_share", 1) not in g.alarms.alarms
    feed_lines(g, clock, 30.0, 4.0, every=25)                       # 4 s of driving: not yet a full window
    assert ("matched_lines_share", 1) not in g.alarms.alarms


def test_a_rover_restart_starts_every_limit_again(tmp_path):
    g, clock = model(tmp_path)
    for t in (50.0, 50.6):
        feed_pitch(g, clock, t, 30.0)
    assert ("pitch_deg", 1) in g.alarms.alarms
    feed_pitch(g, clock, 1.0, 0.0)                            # onboard time went back: a new session
    assert g.session == 2 and not any(a.source == "pitch_deg" for a in g.alarms.alarms.values())
    feed_pitch(g, clock, 1.2, 30.0)
    assert ("pitch_deg", 1) not in g.alarms.alarms            # its persistence runs again from 1.2 s
