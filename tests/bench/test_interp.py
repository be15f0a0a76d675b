"""bench.rover.interp: one-time interpolation equal to np.interp bit for bit; the slip averages too."""

import numpy as np

from bench.rover.build import _cross
from bench.rover.drive import SlipProfile
from bench.rover.interp import interp_one


def test_interp_one_is_np_interp_to_the_last_bit() -> None:
    rng = np.random.default_rng(0)
    for trial in range(300):
        n = int(rng.integers(1, 40))
        xs = (np.cumsum(rng.uniform(1e-4, 0.02, n)) + rng.uniform(-5, 5)).tolist()
        ys = rng.normal(0, 50, n).tolist()
        if trial % 5 == 0:
            ys[: n // 2] = [3.0] * (n // 2)
        for q in [*rng.uniform(xs[0] - 0.05, xs[-1] + 0.05, 20).tolist(), *xs[:3], xs[-1]]:
            assert interp_one(q, xs, ys) == float(np.interp(q, xs, ys))
    assert np.isnan(interp_one(float("nan"), [0.0, 1.0], [0.0, 1.0]))


def test_slip_profile_scalar_paths_match_numpy() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        ts = np.sort(rng.uniform(0, 30, int(rng.integers(1, 6))))
        ss = rng.uniform(0, 1, len(ts))
        prof = SlipProfile(tuple(zip(ts.tolist(), ss.tolist(), strict=True)))
        for _ in range(40):
            t0 = float(rng.uniform(-2, 32))
            t1 = t0 + float(rng.choice([0.0, 0.02, rng.uniform(0, 3)]))
            ref = (float(np.mean(1.0 - np.interp(np.linspace(t0, t1, 3), ts, ss))) if t1 > t0
                   else float(1.0 - np.interp(t0, ts, ss)))
            assert prof.mean_advance(t0, t1, n=3) == ref
            assert float(prof.at(t0)) == float(np.interp(t0, ts, ss))


def test_cross_is_np_cross() -> None:
    rng = np.random.default_rng(2)
    for _ in range(200):
        a, b = rng.normal(size=3), rng.normal(size=3)
        assert _cross(tuple(a.tolist()), b.tolist()).tolist() == np.cross(a, b).tolist()
