"""The window's other panels, offscreen: stuck risk with its trend, terrain, history export, scenario list."""

import csv
import io

import pytest

from estimator.protocols.telemetry.examples import pkt


@pytest.fixture
def window(open_window):
    return open_window(clock=lambda: 0.0, redraw_hz=50)


def test_the_risk_panel_shows_the_level_time_in_it_and_the_projection_to_stuck(window, qtbot):
    window.feed(pkt("alarm_event", 10.0, level=1, value=0.31, threshold=0.3))
    for i in range(60):                     # slip rising 0.05/s: 0.4 -> 0.55 over 3 s
        window.feed(pkt("estimator_state", 10.0 + i / 20, slip=0.4 + 0.0025 * i, slip_sigma=0.01,
                        alarm_level=1))
    qtbot.waitUntil(lambda: "stuck (0.9) in" in window.risk.trend.text(), timeout=2000)
    assert window.risk.state.text() == "CAUTION"
    assert "caution for 2.9 s" in window.risk.since.text()
    projected = float(window.risk.trend.text().split("stuck (0.9) in ")[1].split()[0])
    assert projected == pytest.approx((0.9 - 0.5475) / 0.05, abs=0.5)


def test_the_terrain_view_shows_the_height_map_the_rover_and_the_latest_line(window, qtbot):
    heights = [-32768] * 256
    heights[:16] = range(0, 160, 10)
    window.feed(pkt("reconstruction_tile", 1.0, tile_ix=0, tile_iy=1, cell_m=0.05, heights_mm=heights))
    window.feed(pkt("attitude", 1.0, x_m=0.1, y_m=0.2) + pkt("attitude", 1.05, x_m=0.1, y_m=0.25))
    xs = [-32768] * 96
    xs[:3] = [0, 100, 200]
    window.feed(pkt("scan_profile", 1.05, n_points=3, x_mm=xs, y_mm=[1500] * 96, z_mm=[10] * 96))
    qtbot.waitUntil(lambda: window.terrain.image.image is not None, timeout=2000)
    rect = window.terrain.image.mapRectToParent(window.terrain.image.boundingRect())
    assert (rect.x(), rect.y(), rect.width()) == pytest.approx((0.0, 0.8, 0.8))
    assert window.terrain.z_range[1] > window.terrain.z_range[0]
    assert list(window.terrain.rover.getData()[1]) == pytest.approx([0.25])
    assert list(window.terrain.profile.getData()[0]) == pytest.approx([0.0, 0.1, 0.2])


def test_the_terrain_view_is_redrawn_once_a_second_with_what_came_meanwhile(window):
    now = [10.0]
    window.clock = lambda: now[0]
    window.feed(pkt("attitude", 1.0, x_m=0.1, y_m=0.2))
    window.redraw()
    assert list(window.terrain.rover.getData()[1]) == pytest.approx([0.2])
    window.feed(pkt("attitude", 1.1, x_m=0.1, y_m=0.3))
    now[0] = 10.5
    window.redraw()                                       # within the period: not yet
    assert list(window.terrain.rover.getData()[1]) == pytest.approx([0.2])
    now[0] = 11.0
    window.redraw()
    assert list(window.terrain.rover.getData()[1]) == pytest.approx([0.3])
    assert list(window.terrain.track.getData()[1]) == pytest.approx([0.2, 0.3])


def test_the_history_panel_filters_and_exports_csv(window, tmp_path):
    window.feed(pkt("alarm_event", 1.0, level=1, value=0.31, threshold=0.3))
    window.feed(pkt("alarm_event", 2.0, level=2, previous_level=1, value=0.52, threshold=0.5))
    window.tabs.setCurrentWidget(window.history)
    window.history.event_filter.setCurrentText("raised")
    window.history.level_filter.setCurrentText("warning")
    assert window.history.table.rowCount() == 1
    rows = list(csv.DictReader(io.StringIO(window.history.export(tmp_path / "h.csv").read_text())))
    assert [(r["event"], r["name"], r["threshold"]) for r in rows] == [("raised", "warning", "0.5")]


def test_the_scenarios_panel_lists_what_rover_bench_knows(window, qtbot):
    window.scenarios.list_scenarios()
    qtbot.waitUntil(lambda: window.scenarios.scenarios.count() >= 4, timeout=60_000)
    names = [window.scenarios.scenarios.item(i).text() for i in range(window.scenarios.scenarios.count())]
    assert {"slip_ramp", "ramp_pitch", "flat_standing"} <= set(names)


def test_an_export_that_cannot_be_written_says_why_beside_the_button(window, tmp_path):
    window.feed(pkt("alarm_event", 10.0, level=1, value=0.31, threshold=0.3))
    assert not window.history.save(tmp_path)                                   # a folder, not a file
    assert window.history.export_status.text().startswith(f"not exported: {tmp_path}: Is a directory")
    assert window.history.save(tmp_path / "h.csv") and (tmp_path / "h.csv").exists()
    assert window.history.export_status.text() == f"exported 1 rows to {tmp_path / 'h.csv'}"


def _cut_cells(table) -> list[str]:
    """The header and cell texts that do not fit their column's width (shown with an ellipsis)."""
    metrics, cut = table.fontMetrics(), []
    for c in range(table.columnCount()):
        texts = [table.horizontalHeaderItem(c).text()]
        texts += [table.item(r, c).text() for r in range(table.rowCount()) if table.item(r, c)]
        cut += [t for t in texts if metrics.horizontalAdvance(t) + 6 > table.columnWidth(c)]
    return cut


def test_the_history_and_link_tables_show_every_header_and_cell_whole_at_1400_px(window, qtbot):
    window.resize(1400, 900)
    window.feed(pkt("alarm_event", 1.0, level=1, value=0.31, threshold=0.3))
    window.feed(pkt("alarm_event", 2.0, level=2, previous_level=1, value=0.52, threshold=0.5))
    window.tabs.setCurrentWidget(window.history)
    qtbot.waitUntil(lambda: window.history.table.rowCount() >= 2, timeout=2000)
    assert _cut_cells(window.history.table) == []
    window.tabs.setCurrentWidget(window.link)
    qtbot.waitUntil(lambda: window.link.counts.rowCount() >= 1, timeout=2000)
    assert _cut_cells(window.link.counts) == []
