"""The map under slip at 5 cm/s, on a slip history and a terrain seed outside the library (about 25 s)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from scenarios.format.loader import load_scenario
from scenarios.runners.direct import run
from scenarios.slip_research.histories import random_history


@pytest.mark.slow
def test_map_stays_on_the_ground_at_5_cm_s_on_a_new_history(tmp_path):
    """Steps of slip at 5 cm/s: the lines placed by the matcher's positions, not the lagging filter's.

    Measured on this case: 12.2 mm; placed at the slip filter's position (25f8eeb) it was 22.6 mm, the
    filter's position then lagging the truth after each step by the slip error times the speed.
    """
    scn = load_scenario("slip_steps", mode="direct").with_overrides(seed=41)
    history = random_history(np.random.default_rng(2), 26.0)
    scn = dataclasses.replace(scn, rover=dataclasses.replace(scn.rover, speed_m_s=0.05),
                              slip=dataclasses.replace(scn.slip, profile=history))
    m = run(scn, tmp_path)["metrics"]
    assert m["lines_lost"] == 0
    assert m["compensated_truth_error_mm"] <= 20.0
