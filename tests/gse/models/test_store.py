"""The telemetry store: onboard time, rover and bench apart, bounded memory, clear errors."""

import math

import numpy as np
import pytest

from gse.models.store import BENCH, ROVER, TelemetryStore


def test_rows_against_onboard_time_and_windows():
    store = TelemetryStore()
    ch = store.define("state", ["slip", "sigma"])
    for i in range(3000):
        store.append("state", 0.05 * i, slip=i / 3000)
    assert len(ch) == 3000 and math.isnan(ch.column("sigma")[0])
    sl = ch.window(10.0, 20.0)
    assert ch.t()[sl][0] == pytest.approx(10.0) and ch.t()[sl][-1] == pytest.approx(20.0)
    assert store.latest_t_s() == pytest.approx(149.95)
    assert ch.last()["slip"] == pytest.approx(2999 / 3000)


def test_bench_data_is_kept_apart_and_marked():
    store = TelemetryStore()
    store.define("state", ["travel"])
    truth = store.define("truth", ["travel"], origin=BENCH)
    assert truth.bench_only and not store.rover["state"].bench_only
    store.append("truth", 1.0, origin=BENCH, travel=0.1)
    with pytest.raises(KeyError, match="no rover channel 'truth'"):
        store.append("truth", 1.0, travel=0.1)
    with pytest.raises(ValueError, match="already a bench channel"):
        store.define("truth", ["travel"], origin=ROVER)
    assert math.isnan(store.latest_t_s())   # bench time is not the rover's


def test_bad_rows_are_refused_with_the_reason():
    store = TelemetryStore()
    store.define("state", ["slip"])
    with pytest.raises(ValueError, match="not a finite number"):
        store.append("state", math.nan, slip=0.1)
    with pytest.raises(ValueError, match="unknown fields"):
        store.append("state", 1.0, slipp=0.1)
    with pytest.raises(KeyError, match="has no field"):
        store.rover["state"].column("x")


def test_memory_is_bounded_and_time_resets_are_counted():
    store = TelemetryStore(max_rows=5000)
    ch = store.define("state", ["slip"])
    for i in range(12000):
        store.append("state", float(i), slip=1.0)
    assert len(ch) <= 5000 and ch.t()[-1] == 11999.0 and np.all(np.diff(ch.t()) > 0)
    store.append("state", 0.0, slip=1.0)    # the rover rebooted: its clock restarted
    assert ch.time_resets == 1
