"""The reference map is built off the app's loop: the moving lines wait in order, the loop goes on."""

from __future__ import annotations

import threading
from typing import ClassVar

import pytest

from estimator.onboard import slip_stage
from estimator.onboard.slip_stage import OnboardSlip
from estimator.slip.travel import TravelConfig


class SlowStage:
    """A travel stage whose build waits for the test (a loaded host's seconds)."""

    release = threading.Event()
    built: ClassVar[list[int]] = []

    def __init__(self, reference, config) -> None:
        assert self.release.wait(60.0), "the test never released the build"
        self.built.append(len(reference))
        self.origin = (0.0, 0.0)

    def update(self, result):
        return None


@pytest.fixture
def slow(monkeypatch):
    SlowStage.release = threading.Event()
    SlowStage.built = []
    monkeypatch.setattr(slip_stage, "TravelStage", SlowStage)
    return SlowStage


def test_the_map_is_built_in_a_thread_and_taken_when_done(slow):
    slip = OnboardSlip(TravelConfig())
    slip.reference = ["line"] * 3  # the reference sweep's results
    assert not slip.ready(), "the build has started; the loop goes on"
    assert not slip.ready() and slip.stage is None
    slow.release.set()
    assert slip.ready(wait=True)
    assert isinstance(slip.stage, SlowStage) and slow.built == [3]
    assert slip.ready(), "built once"
    assert slow.built == [3]


def test_no_reference_needs_no_build_and_a_failed_build_is_raised_in_the_loop(slow, monkeypatch):
    assert OnboardSlip(TravelConfig()).ready()

    def fail(reference, config):
        raise ValueError("no overlap")

    monkeypatch.setattr(slip_stage, "TravelStage", fail)
    slip = OnboardSlip(TravelConfig())
    slip.reference = ["line"]
    with pytest.raises(ValueError, match="no overlap"):
        slip.ready(wait=True)
