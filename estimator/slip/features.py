"""Feature points of a scan line (paper section 5.2, Figure 11), registry by name: F1, F2."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from estimator.errors import ConfigError

FeatureExtractor = Callable[[np.ndarray, int], np.ndarray]
"""Takes points (N, 3) (NaN rows allowed) and a feature count; returns indices into the points."""


def _check_count(n_features: int) -> None:
    """Feature counts are even (a maximum and a minimum each time) and at least 2."""
    if not isinstance(n_features, int) or n_features < 2 or n_features % 2:
        raise ConfigError(f"n_features={n_features!r}: must be an even integer >= 2")


def f1_segments(points: np.ndarray, n_features: int) -> np.ndarray:
    """F-1: n/2 equal-count segments of the valid points (line order, XZ); max and min Z of each."""
    _check_count(n_features)
    valid = np.flatnonzero(np.isfinite(points).all(axis=1))
    n_seg = n_features // 2
    if valid.size < n_features:
        return np.zeros(0, dtype=int)
    # the segments of np.array_split, as rows of a padded (n_seg, longest) index table
    size, extra = divmod(valid.size, n_seg)
    k = np.arange(n_seg)
    start = k * size + np.minimum(k, extra)
    pos = start[:, None] + np.arange(size + (extra > 0))[None, :]
    inside = pos < (start + size + (k < extra))[:, None]
    seg = valid[np.where(inside, pos, 0)]
    z = points[seg, 2]
    hi = np.where(inside, z, -np.inf).argmax(axis=1)
    lo = np.where(inside, z, np.inf).argmin(axis=1)
    return np.column_stack([seg[k, hi], seg[k, lo]]).ravel().astype(int)


def f2_extremes(points: np.ndarray, n_features: int, exclude_points: int = 5) -> np.ndarray:
    """F-2: repeatedly the max and min Z of the line, excluding ``exclude_points`` steps on each side.

    The neighbourhood is counted in LRF steps (rows of ``points``, NaN rows included): the paper ties
    it to a multiple of the LRF resolution, so a no-echo step still counts as a step.
    """
    _check_count(n_features)
    if isinstance(exclude_points, bool) or not isinstance(exclude_points, int) or exclude_points < 0:
        raise ConfigError(f"exclude_points={exclude_points!r}: must be an integer >= 0")
    fin = np.isfinite(points).all(axis=1)
    if fin.sum() < n_features:
        return np.zeros(0, dtype=int)
    z = np.where(fin, points[:, 2], np.nan)
    hi = np.where(fin, z, -np.inf)
    lo = np.where(fin, z, np.inf)
    out = []
    for _ in range(n_features // 2):
        for arr, pick in ((hi, np.argmax), (lo, np.argmin)):
            k = int(pick(arr))
            if not np.isfinite(arr[k]):
                continue
            out.append(k)
            a, b = max(0, k - exclude_points), k + exclude_points + 1
            hi[a:b] = -np.inf
            lo[a:b] = np.inf
    return np.array(out, dtype=int)


FEATURES: dict[str, FeatureExtractor] = {"F1": f1_segments, "F2": f2_extremes}
"""Feature extractors by name."""


def get_extractor(name: str) -> FeatureExtractor:
    """The feature extractor registered under ``name``."""
    try:
        return FEATURES[name]
    except KeyError:
        raise ConfigError(f"unknown feature extractor {name!r}; valid: {sorted(FEATURES)}") from None


def extract(name: str, points: np.ndarray, n_features: int) -> np.ndarray:
    """Indices of ``n_features`` feature points of the line by the named method."""
    return get_extractor(name)(np.asarray(points, dtype=float), n_features)
