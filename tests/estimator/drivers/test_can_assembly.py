"""The AMU cycle stamps from the bus clock (motor statuses in whole ms), fed frame by frame."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.drivers.can_assembly import AmuAssembler, BusClock, CanDevicesStats
from estimator.protocols.amu import AmuAccel, AmuAngles, AmuRates

TILT_ID = 0x101


def _cycle(amu: AmuAssembler) -> float:
    """One complete 0x041/0x042/0x043 cycle; its stamp."""
    assert amu.add(AmuAngles(1.0, 2.0, 3.0)) is None and amu.add(AmuRates(0.0, 0.0, 0.0)) is None
    sample = amu.add(AmuAccel(0.0, 0.0, 1.0))
    assert sample is not None
    return sample.t_s


@pytest.mark.parametrize("late_ms", [0.0, 0.3, 0.49])
def test_amu_stamps_never_repeat_when_a_late_status_rounds_onto_a_cycle(late_ms):
    """A status tick just after an AMU boundary (the AMU cycle goes first) carries that boundary's ms:
    the next cycle is one period on, not a second sample at the same time."""
    clock, stats = BusClock(), CanDevicesStats()
    amu = AmuAssembler(clock, stats)
    clock.status_time_s(TILT_ID, 5000)
    stamps = [_cycle(amu), _cycle(amu), _cycle(amu)]  # the cycles at 5.000, 5.020, 5.040
    clock.status_time_s(TILT_ID, round(5040 + late_ms))  # measured late_ms after the 5.040 cycle
    stamps += [_cycle(amu), _cycle(amu)]  # 5.060, 5.080
    np.testing.assert_allclose(stamps, [5.0, 5.02, 5.04, 5.06, 5.08], atol=1e-9)
    assert stats.incomplete_amu == 0


def test_amu_stamps_take_a_later_status_time():
    clock = BusClock()
    amu = AmuAssembler(clock, CanDevicesStats())
    clock.status_time_s(TILT_ID, 5000)
    first = [_cycle(amu), _cycle(amu)]
    clock.status_time_s(TILT_ID, 5033)  # a status between cycles: the next cycle takes its time
    assert first == [5.0, 5.02] and _cycle(amu) == pytest.approx(5.033)
