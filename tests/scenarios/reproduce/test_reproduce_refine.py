"""Attitude refined by the scans on ramp_pitch (direct mode): mesh and truth errors below the sensor's."""

import pytest

from scenarios.reproduce.compensation.fig9 import run_seed
from scenarios.reproduce.compensation.refine import TARGET_MM, scenario


@pytest.mark.slow
def test_refinement_beats_a_2_deg_sensor_on_ramp_pitch():
    sensor, refined = (run_seed(scenario(2.0, refine, seed_offset=5)) for refine in (False, True))
    mesh, truth = "compensated_mesh_error_mm", "compensated_truth_error_mm"
    assert sensor[mesh] > TARGET_MM  # the sensor alone misses the target ...
    assert refined[mesh] <= TARGET_MM  # ... the refined lines meet it
    assert refined[truth] < 0.6 * sensor[truth]  # and they are closer to the true surface too
    assert refined["lines_lost"] == 0
