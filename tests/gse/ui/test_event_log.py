"""The event log on the real offscreen window: a rover restart, the link going stale and coming back, and
alarms raised and cleared are each an event with its UTC and onboard time, in the order they happened, shown
on the Event log tab (filtered by kind) and exported as CSV."""

import csv

from estimator.protocols.telemetry.examples import pkt


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def test_restarts_the_link_and_alarms_are_events_in_order_with_utc_and_onboard_time(open_window, tmp_path):
    clock = Clock()
    w = open_window(size=(1400, 900), clock=clock, stale_after_s=1.5, redraw_hz=50)
    w.utc = lambda: 1_798_000_000.0 + clock.t
    w.feed(pkt("status", 10.0, boot_id=1))
    w.feed(pkt("alarm_event", 10.5, alarm_id=0, level=1, value=0.31, threshold=0.3))
    clock.t = 3.0
    w.redraw()                                                    # quiet for 3 s: STALE
    clock.t = 4.0
    w.feed(pkt("status", 2.0, boot_id=2))                         # back, and restarted
    events = [(e.kind, e.text, e.t_s, e.utc) for e in w.events.entries]
    assert [(k, t) for k, t, _, _ in events] == [
        ("alarm", "alarm CAUTION raised value 0.310 threshold 0.300"),
        ("link", "link STALE: no telemetry in time"),
        ("session", "rover restart: session 2: new boot id 2 (was 1)"),      # the old session ends first
        ("alarm", "alarm CAUTION cleared value 0.310 threshold 0.300 (rover restarted)"),
        ("link", "link back: telemetry again")]
    assert [t for _, _, t, _ in events] == [10.5, 10.5, 10.5, 10.5, 2.0]    # the new session's time
    assert events[0][3] == "2026-12-23T04:26:40.000Z" and events[1][3] == "2026-12-23T04:26:43.000Z"
    w.show_tab("event log")
    panel = w.events_panel
    panel.kind_filter.setCurrentText("link")
    assert [panel.table.item(r, 3).text() for r in range(panel.table.rowCount())] == [
        "link STALE: no telemetry in time", "link back: telemetry again"]
    assert panel.table.item(0, 0).text() == "2026-12-23T04:26:43.000Z"
    assert panel.table.item(0, 1).text() == "10.50"
    assert panel.save(tmp_path / "events.csv")
    rows = list(csv.DictReader((tmp_path / "events.csv").open()))
    assert len(rows) == 5 and rows[2]["kind"] == "session" and rows[0]["onboard_t_s"] == "10.500"
