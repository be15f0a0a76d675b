"""The pace a HIL run got, as the bench measured it (its result metrics), for the tests that run one.

A HIL test asks the bench for a speed; a loaded machine may give it less (the bench then lags the
wall clock, it never runs ahead of it). These tests judge what the run produced, not how fast it ran:
they ask for a speed that the bench and the onboard together hold on a 2-core machine beside other
work (1x for slip runs, whose onboard matches every moving line; at most 2x for the others), and they
check the pace the run reports and name it in their failure messages.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

SLIP_SPEED = 1.0
"""Speed of a HIL run whose onboard runs the slip stage. slip_ramp in the GSE live test beside two busy
processes: at 4x the onboard fell more than 10 s behind the lines and ended its run for a CAN silence
(exit 3, twice out of two, when its silence watch still counted a busy pass as silence; it measures up
to the last empty poll now: tests/estimator/onboard/test_watchdog.py); at 1x it got 0.88x and passed."""
HIL_SPEED = 2.0
"""Speed of the other HIL runs (no slip stage, a light onboard): beside two busy processes (and the
other helpers' load) ramp_pitch and three_wheel_roll got 0.66x and 0.62x of it, and passed."""


def pace_note(metrics: Mapping[str, Any]) -> str:
    """'asked 1x, got 0.88x (worst lag 4.8 s)': the pace of a HIL run, for an assertion's message."""
    if "real_time_factor" not in metrics:
        return "pace unknown (the run produced no metrics)"
    return (f"asked {metrics['speed']:g}x, got {metrics['real_time_factor']:.2f}x "
            f"(worst lag {metrics['max_lag_s']:.1f} s)")


def check_pace(metrics: Mapping[str, Any], speed: float) -> None:
    """The run reports the pace it got, and the bench never ran ahead of the speed it was asked for."""
    assert metrics["speed"] == speed, pace_note(metrics)
    assert 0.0 < metrics["real_time_factor"] <= 1.02 * speed, pace_note(metrics)
    assert metrics["max_lag_s"] >= 0.0, pace_note(metrics)
