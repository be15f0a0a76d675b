"""fig16 and table5: their checks judge the paper's claims (and can fail), and --seeds is honoured."""

from __future__ import annotations

import argparse

import pytest

from scenarios.reproduce import fig16, table5


def _fig16_seed(eq4: float, spline: float, filt: float, halves: tuple[float, float]) -> dict:
    rmse = {"slip_eq4": eq4, "slip_spline": spline, "slip_filter": filt}
    run = {m: {"rmse": dict(rmse), "spline_halves": list(halves), "metrics": {}, "series": {}}
           for m in fig16.MATCHERS}
    run["dense"]["rmse"]["slip_filter"] = filt
    run["move_start_s"] = 7.0
    return run


@pytest.mark.parametrize(("seed", "failing"), [
    ((0.6, 0.1, 0.03, (0.15, 0.05)), set()),
    ((0.15, 0.1, 0.03, (0.15, 0.05)), {f"raw eq. 4 is far noisier than the spline (F1+{m}, at least 2x)"
                                       for m in ("M2", "M2z")}),
    ((0.6, 0.1, 0.03, (0.05, 0.15)),
     {f"the spline approaches the truth as time goes on (F1+{m}: 2nd half < 1st half)"
      for m in ("M2", "M2z")}),
    ((0.6, 0.1, 0.2, (0.15, 0.05)), {"the project's filter with dense beats the paper's spline (F1+M2)",
                                     "the filter with dense: slip RMSE <= 0.05"}),
])
def test_fig16_checks_judge_the_seed_means(monkeypatch, seed, failing):
    asked = []
    monkeypatch.setattr(fig16, "_one_seed", lambda k: asked.append(k) or _fig16_seed(*seed))
    result = fig16.main(argparse.Namespace(json=None, out=None, seeds=3))
    assert asked == [0, 1, 2] and result["seeds"] == 3 and len(result["rmse_per_seed"]) == 3
    assert {name for name, ok in result["checks"].items() if not ok} == failing
    assert result["passed"] is (not failing)


def _table5_seed(ms_m1: list[float], ms_m2: list[float]) -> dict[str, list[float]]:
    return {"F1+M1": ms_m1, "F1+M2": ms_m2, "F1+M2z": [2 * v for v in ms_m2]}


@pytest.mark.parametrize(("m1", "m2", "failing"), [
    ([0.9, 1.2, 1.9, 3.9], [1.0, 1.2, 2.0, 3.0], set()),
    ([0.9, 1.2, 1.1, 3.9], [1.0, 1.2, 2.0, 3.0],
     {"F1+M1 costs more with every partition count (paper 0.91 .. 3.93)"}),
    ([0.9, 1.2, 1.9, 2.5], [1.0, 1.2, 2.0, 3.0],
     {"M-1 grows faster than M-2 from 1 to 10 partitions (paper 4.3x against 3.0x)"}),
    ([9.0, 12.0, 19.0, 39.0], [10.0, 12.0, 20.0, 30.0],
     {"every method and partition count within one pan rotation (50 ms)"}),
])
def test_table5_checks_judge_the_measured_times(monkeypatch, m1, m2, failing):
    asked = []
    monkeypatch.setattr(table5, "_seed_ms", lambda k, n: asked.append(k) or _table5_seed(m1, m2))
    result = table5.main(argparse.Namespace(json=None, out=None, seeds=2))
    assert asked == [0, 1] and result["seeds"] == 2
    assert result["table5"]["relative"]["F1+M2"][0] == 1.0
    assert {name for name, ok in result["checks"].items() if not ok} == failing
    assert result["passed"] is (not failing)
