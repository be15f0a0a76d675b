"""The real window (offscreen) after bad packets and broken displays: a display that raises is counted and
logged once per kind while the single-shot redraw timer goes on and STALE rises on time; a tile packet with
spread-out indices is refused (the height grid is bounded by the interface document); and after any one
packet the document allows the window redraws and raises STALE, while one it does not is refused, counted."""

from __future__ import annotations

import logging
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from estimator.protocols import telemetry as tm
from estimator.protocols.telemetry.definitions import TILE_CELLS, TILE_INDEX_LIMIT
from estimator.protocols.telemetry.examples import pkt
from tests.estimator.protocols.test_telemetry_auth import allowed_packets, patched

STALE_S = 1.0


@pytest.fixture
def clocked(open_window):
    now = [0.0]
    window = open_window(size=(900, 600), clock=lambda: now[0], stale_after_s=STALE_S)
    return window, now


def test_a_display_that_raises_is_counted_once_per_kind_and_the_redraws_and_stale_go_on(clocked, qtbot,
                                                                                         caplog):
    window, now = clocked
    calls = []

    def broken(terrain, now_s=None):
        calls.append(1)
        raise MemoryError("a 2 TiB height grid")

    window.terrain.refresh = broken
    window.feed(pkt("attitude", 5.0))
    start = window.redraws
    with caplog.at_level(logging.ERROR, logger="rover-gse.window"):
        qtbot.waitUntil(lambda: window.redraws >= start + 4, timeout=20_000)      # the timer restarts itself
    assert "STALE" not in window.status.text()
    now[0] = 10 * STALE_S                                                        # the rover fell silent
    qtbot.waitUntil(lambda: "STALE" in window.status.text(), timeout=10_000)
    errors = window.ground.counters.display_errors
    assert set(errors) == {"terrain: MemoryError"} and errors["terrain: MemoryError"] == len(calls) >= 4
    assert [r.getMessage() for r in caplog.records].count(
        "display terrain raised MemoryError; counted, drawing goes on") == 1
    assert "DISPLAY ERRORS" in window.status.text() and window.timer.isActive()
    assert window.ground.counters.to_dict()["display_errors"] == dict(errors)


def test_a_tile_with_spread_indices_is_refused_and_the_grid_stays_within_the_document(clocked):
    window, _ = clocked
    spread = patched(patched(pkt("reconstruction_tile", 1.0), "reconstruction_tile", "tile_ix", "h", -32768),
                     "reconstruction_tile", "tile_iy", "h", 32767)
    window.feed(spread)
    c = window.ground.counters
    assert c.rejected["reconstruction_tile"] == 1 and c.reasons["out_of_bounds"] == 1
    for ix, iy in ((-TILE_INDEX_LIMIT, -TILE_INDEX_LIMIT), (TILE_INDEX_LIMIT - 1, TILE_INDEX_LIMIT - 1)):
        window.feed(pkt("reconstruction_tile", 1.0, tile_ix=ix, tile_iy=iy))
    grid, _ = window.ground.terrain.height_map()
    assert grid.shape == (2 * TILE_INDEX_LIMIT * TILE_CELLS,) * 2  # the extent at most: 1024 x 1024
    with pytest.raises(ValueError, match="extent"):
        window.ground.terrain.add_tile(TILE_INDEX_LIMIT, 0, 0.02, [0] * TILE_CELLS ** 2)
    window.redraw()
    assert not c.display_errors and c.received["reconstruction_tile"] == 2


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(packet=allowed_packets())
def test_after_any_packet_the_document_allows_the_window_redraws_and_raises_stale_on_time(clocked, packet):
    window, now = clocked
    window.reset()
    name, t_s, values = packet
    now[0] = 0.0
    window.feed(pkt("attitude", 1.0))                  # the rover talks (STALE is about its telemetry)
    window.feed(tm.encode_packet(name, t_s, values))
    redraws = window.redraws
    window.redraw()
    assert window.redraws == redraws + 1 and window.timer.isActive()
    assert "STALE" not in window.status.text()
    now[0] = STALE_S + 0.5
    window.redraw()
    assert "STALE" in window.status.text(), window.status.text()
    assert not window.ground.counters.display_errors
    window.timer.stop()


BOUNDED = [(d.name, f) for d in tm.PACKETS.values() if d.kind == "tm" for f in d.fields if f.bounds]
_FMT = {"f32": "f", "i16": "h", "u8": "B"}


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.sampled_from(BOUNDED), st.data())
def test_a_packet_the_document_does_not_allow_is_refused_and_counted(clocked, bounded, data):
    window, _ = clocked
    name, f = bounded
    lo, hi = f.bounds
    fmt = _FMT[f.type]
    if fmt == "f":
        value = data.draw(st.one_of(st.floats(min_value=hi, exclude_min=True, width=32, allow_nan=False),
                                    st.floats(max_value=lo, exclude_max=True, width=32, allow_nan=False)))
    else:
        top = {"h": 32767, "B": 255}[fmt]
        bottom = {"h": -32768, "B": 0}[fmt]
        choices = [v for v in (st.integers(int(hi) + 1, top) if hi < top else None,
                               st.integers(bottom, int(lo) - 1) if lo > bottom else None) if v is not None]
        value = data.draw(st.one_of(*choices))
    c = window.ground.counters
    before = (c.total_received, c.reasons["out_of_bounds"])
    window.feed(patched(pkt(name, 1.0), name, f.name, fmt, value))
    assert (c.total_received, c.reasons["out_of_bounds"]) == (before[0], before[1] + 1)
    assert struct.calcsize(">" + fmt) == f.size
