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
