"""benchmarks/devices/bench_direct_sim.py --against: the pairs' medians and ratios."""

import importlib.util
from pathlib import Path

import pytest

PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "devices" / "bench_direct_sim.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_direct_sim", PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(cpu: float, wall: float, load: float) -> dict:
    return {"real_time_factor_cpu_median": cpu, "real_time_factor_median": wall, "load_at_start": load}


def test_pair_ratios_are_taken_pair_by_pair_and_their_median_quoted(bench):
    here = [_run(8.0, 4.0, 2.0), _run(6.0, 1.0, 9.0), _run(10.0, 3.0, 1.0)]
    other = [_run(4.0, 2.0, 3.0), _run(2.0, 2.0, 8.0), _run(5.0, 1.0, 1.5)]
    out = bench.pair_summary(here, other)
    cpu = out["real_time_factor_cpu_median"]
    assert cpu["here"] == 8.0 and cpu["other"] == 4.0
    assert (cpu["pair_ratio_median"], cpu["pair_ratio_min"], cpu["pair_ratio_max"]) == (2.0, 2.0, 3.0)
    wall = out["real_time_factor_median"]
    assert (wall["pair_ratio_median"], wall["pair_ratio_min"], wall["pair_ratio_max"]) == (2.0, 0.5, 3.0)
    assert out["pairs"] == 3 and out["load_at_start"] == {"min": 1.0, "max": 9.0}


def test_unequal_sides_are_refused(bench):
    with pytest.raises(ValueError):
        bench.pair_summary([_run(1.0, 1.0, 1.0)], [])
