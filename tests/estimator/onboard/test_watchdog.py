"""The device silence watch on an injected clock: silence is proved by a poll that found nothing, and
only for the time up to that poll (a program busy after it has not heard the bus since)."""

from __future__ import annotations

import pytest

from estimator.errors import DeviceTimeout
from estimator.onboard.watchdog import SilenceWatch


class Clock:
    """A monotonic clock the test moves by hand."""

    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def watch(clock: Clock, limit_s: float = 10.0) -> SilenceWatch:
    return SilenceWatch("can: test: no motor status frames", limit_s, lambda s: s == "motor", clock)


def test_a_device_silent_past_the_limit_at_an_empty_poll_is_a_timeout():
    clock = Clock()
    w = watch(clock)
    w.fed(["motor"])
    clock.t += 10.5
    w.fed([])
    with pytest.raises(DeviceTimeout, match=r"silent for 10\.5 s \(limit 10 s; 1 samples, then nothing"):
        w.check()


def test_frames_found_after_a_busy_spell_are_no_silence():
    clock = Clock()
    w = watch(clock)
    w.fed(["motor"])
    clock.t += 30.0          # busy, say building the reference map: the frames wait in the port
    w.fed(["amu", "motor"])
    w.check()


def test_only_other_devices_frames_are_no_proof_for_this_one_until_the_limit():
    clock = Clock()
    w = watch(clock)
    w.fed(["motor"])
    clock.t += 5.0
    w.fed(["amu"])
    w.check()                # 5 s: within the limit


def test_a_pass_busy_after_an_empty_poll_does_not_prove_silence():
    clock = Clock()
    w = watch(clock)
    w.fed(["motor"])
    clock.t += 0.02
    w.fed([])                # nothing new 20 ms after the last status: no silence yet
    clock.t += 10.8          # this pass then processes a backlog of lines for 10.8 s
    w.check()                # the bus was heard 20 ms before the empty poll: not silent


def _status(t_s: float):
    from estimator.protocols.samples import TiltSample

    return TiltSample(t_s, 0.5)


def _attitude(t_s: float):
    from estimator.protocols.samples import AttitudeSample

    return AttitudeSample(t_s, 0.0, 0.0, 0.0)


def _statuses(t0_s: float, t1_s: float) -> list:
    n = round((t1_s - t0_s) / 0.02)
    return [_status(t0_s + 0.02 * k) for k in range(n + 1)]


def test_an_amu_silent_while_the_motors_report_is_a_timeout_past_the_limit_of_their_device_time():
    from estimator.onboard.watchdog import DeviceTimeSilence

    w = DeviceTimeSilence("amu: test: no attitude frames", 3.0)
    w.fed([_status(10.0), _attitude(10.0)])
    w.fed(_statuses(10.02, 13.0))
    w.check()                                   # 3.0 s of device time: at the limit, not past it
    w.fed([_status(13.04)])
    with pytest.raises(DeviceTimeout, match=r"silent for 3\.0 s of device time while the motor drivers "
                                            r"report \(limit 3 s; 1 samples, then nothing received\)"):
        w.check()


def test_the_amu_device_time_watch_ignores_the_host_and_a_bus_that_was_away():
    from estimator.onboard.watchdog import BUS_GAP_S, DeviceTimeSilence

    w = DeviceTimeSilence("amu: test: no attitude frames", 3.0)
    w.fed([_status(10.0), _attitude(10.0)])
    w.check()                                   # a host stall: nothing arrives, no clock advances
    w.fed([_status(10.0 + BUS_GAP_S + 5.0)])    # the adapter away for 5 s: the bus's gap, not the AMU's
    w.fed(_statuses(15.52, 17.0))
    w.check()
    assert w.quiet_s == pytest.approx(1.5, abs=1e-6)
    w.fed([_attitude(17.0), *_statuses(17.02, 19.0)])
    w.check()                                   # each attitude sample starts the count again
    assert w.quiet_s == pytest.approx(2.0, abs=1e-6)


def test_an_amu_never_heard_is_silent_from_the_first_status():
    from estimator.onboard.watchdog import DeviceTimeSilence

    w = DeviceTimeSilence("amu: test: no attitude frames", 3.0)
    w.fed(_statuses(0.0, 3.1))
    with pytest.raises(DeviceTimeout, match="nothing ever received"):
        w.check()
