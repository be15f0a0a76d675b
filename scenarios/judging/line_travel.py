"""Per-line travel against the truth (the Figure 15 measure): every moving line matched from a true prior.

The prior of line i is the true position at line i-1 and the true (no slip: commanded) travel since,
the previous position moved by ``prior_off_m``; positions are taken at the middle of each rotation,
relative to the standing rover. The error of a line is d_est - d_true (mm; NaN: a flagged
no-estimate), the travel by equation 3.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Iterator, Mapping

import numpy as np

from estimator.slip.matching import MatchPrior
from estimator.slip.reference.refmap import LevelLine, ReferenceMap
from estimator.slip.travel import TravelConfig, level_line, reference_map


def standing_base(ref: list, rover: dict) -> dict[str, float]:
    """The standing rover's true position (mean over the reference sweep): the map frame's origin."""
    t_ref = float(np.mean([r.t_s for r in ref]))
    return {k: float(np.interp(t_ref, rover["t"], rover[k])) for k in ("forward_m", "x", "y", "z")}


def forward_at(rover: dict, t_s: float | np.ndarray) -> np.ndarray:
    """True position along the start heading at the given times (the rover truth channel)."""
    return np.interp(t_s, rover["t"], rover["forward_m"])


def line_cases(ref: list, moving: list, rover: dict,
               prior_off_m: float = 0.0) -> Iterator[tuple[LevelLine, MatchPrior, float, float]]:
    """(line, prior, d_true, y_true) of every moving line after the first."""
    base = standing_base(ref, rover)
    for prev, cur in itertools.pairwise(moving):
        tp, tc = prev.t_s + 0.025, cur.t_s + 0.025
        yp, yc = forward_at(rover, tp) - base["forward_m"], forward_at(rover, tc) - base["forward_m"]
        xp = float(np.interp(tp, rover["t"], rover["x"])) - base["x"]
        zp = float(np.interp(tp, rover["t"], rover["z"])) - base["z"]
        line = level_line(cur, np.asarray(cur.pose.position, dtype=float))
        prior = MatchPrior(float(yp) + prior_off_m, float(yc - yp), xp, zp)
        yield line, prior, float((yc - yp - prior_off_m) / np.cos(line.pitch_rad)), float(yc)


def line_errors_mm(matchers: Mapping, ref: list, moving: list, rover: dict, prior_off_m: float = 0.0,
                   refmap: ReferenceMap | None = None) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Per-line travel error (mm) and match time (ms) of each matcher, against the standing sweep's map."""
    rm = reference_map(ref, TravelConfig())[0] if refmap is None else refmap
    errors: dict[str, list] = {k: [] for k in matchers}
    times: dict[str, list] = {k: [] for k in matchers}
    for line, prior, d_true, _ in line_cases(ref, moving, rover, prior_off_m):
        for k, m in matchers.items():
            t0 = time.perf_counter()
            est = m.match(line, rm, prior)
            times[k].append(1e3 * (time.perf_counter() - t0))
            errors[k].append(1e3 * (est.d_m - d_true) if est.valid else np.nan)
    return ({k: np.array(v) for k, v in errors.items()}, {k: np.array(v) for k, v in times.items()})


def line_metrics(err_mm: np.ndarray, ms: np.ndarray) -> dict[str, float]:
    """The Figure 15 measures of one matcher: RMSE, p95 |error|, share within 10 mm, invalid, time."""
    fin = err_mm[np.isfinite(err_mm)]
    nan = float("nan")
    return {"line_rmse_mm": float(np.sqrt(np.mean(fin**2))) if fin.size else nan,
            "line_p95_mm": float(np.percentile(np.abs(fin), 95)) if fin.size else nan,
            "line_within_10mm": float(np.mean(np.abs(np.nan_to_num(err_mm, nan=np.inf)) < 10.0))
            if err_mm.size else 0.0,
            "line_invalid": int(np.isnan(err_mm).sum()), "line_count": int(err_mm.size),
            "line_median_ms": float(np.median(ms)) if ms.size else nan,
            "line_p99_ms": float(np.percentile(ms, 99)) if ms.size else nan}
