"""The onboard downlinks the acknowledgements it holds (alarm_acks): at once after an accepted ack_alarm and
with the counters every second, so every ground tool on the downlink shows the same (fake drivers, real
UDP sockets)."""

from __future__ import annotations

from estimator.protocols import telemetry as tm
from tests.estimator.onboard.test_onboard_commands import KEY, rig  # noqa: F401 (the fixture)


def _acks(sock) -> list[tm.Packet]:
    out = []
    while True:
        try:
            data = sock.recv(4096)
        except BlockingIOError:
            return out
        out.extend(p for p in tm.decode_datagram(data) if p.name == "alarm_acks")


def test_an_accepted_ack_is_downlinked_at_once_with_the_window_of_latest_changes(rig):  # noqa: F811
    app, _, ground, up = rig
    app.ground.out.alarms_sent = 40                 # forty level changes sent so far (ids 0..39)
    ground.sendto(tm.encode_command("ack_alarm", 1, KEY, {"alarm_id": 37}), up)
    got: list[tm.Packet] = []
    for _ in range(20):
        app.step()
        got += _acks(ground)
        if any(tm.acked_ids(p.values) for p in got):
            break
    last = [p for p in got if tm.acked_ids(p.values)][-1]
    assert (last["first_id"], last["count"]) == (8, tm.ACK_WINDOW) and tm.acked_ids(last.values) == [37]
    ground.sendto(tm.encode_command("ack_alarm", 2, KEY, {"alarm_id": tm.ALL_ALARMS}), up)
    for _ in range(20):
        app.step()
        got = _acks(ground)
        if got:
            break
    assert tm.acked_ids(got[-1].values) == list(range(8, 40))


def test_the_window_both_ways():
    fields = tm.ack_fields({0, 2, 5}, 6)
    assert fields == {"first_id": 0, "count": 6, "acked": 0b100101}
    assert tm.acked_ids(fields) == [0, 2, 5]
    assert tm.acked_ids(tm.ack_fields(set(), 0)) == []
    wrapped = tm.ack_fields({tm.ALARM_IDS + 1}, tm.ALARM_IDS + 3)   # ids count modulo 65535
    assert tm.acked_ids(wrapped) == [1]
