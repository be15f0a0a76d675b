"""The alarm history: filter by event, level, onboard time and text; CSV export."""

import csv
import io

import pytest

from gse.models.alarms import AlarmModel


@pytest.fixture
def model():
    m = AlarmModel()
    m.on_event(1.0, 1, 0.31, 0.3, 0.02, now_s=0.0)
    m.on_event(2.0, 2, 0.52, 0.5, 0.03, now_s=0.0)
    m.on_event(6.0, 0, 0.1, 0.25, 0.01, now_s=0.0)
    m.acknowledge_all(1.0)
    return m


def test_filter_by_event_level_time_and_text(model):
    h = model.history
    assert [e.level for e in h.filter(events=["raised"])] == [1, 2]
    assert {e.event for e in h.filter(levels=[2])} >= {"raised", "cleared", "acknowledged"}
    assert all(e.t_s >= 2.0 for e in h.filter(t_from_s=2.0))
    assert [e.event for e in h.filter(text="WARNING", events=["raised"])] == ["raised"]
    with pytest.raises(ValueError, match="allowed are"):
        h.filter(events=["exploded"])


def test_csv_export_round_trips_the_entries(model, tmp_path):
    path = model.history.export_csv(tmp_path / "h.csv", model.history.filter(events=["raised"]))
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    assert [(r["name"], float(r["value"]), float(r["threshold"])) for r in rows] == [
        ("caution", 0.31, 0.3), ("warning", 0.52, 0.5)]
    assert "rx_s" not in rows[0] and rows[0]["utc"].endswith("Z")   # never the tool's monotonic clock
    model.utc = lambda: 1_766_500_000.25
    model.on_event(7.0, 1, 0.33, 0.3, 0.02, now_s=5.0)
    assert model.history.entries[-1].utc == "2025-12-23T14:26:40.250Z"
    stale = AlarmModel()
    stale.on_telemetry(1.0, 0.0)
    stale.tick(10.0)
    (row,) = csv.DictReader(io.StringIO(stale.history.to_csv()))
    assert row["event"] == "stale" and row["value"] == ""
