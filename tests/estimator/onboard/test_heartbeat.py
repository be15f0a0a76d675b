"""The onboard's heartbeat thread: a status packet a period whatever the main loop does, stopped on close."""

import threading
import time

from estimator.onboard.ground.heartbeat import Heartbeat, new_boot_id


def test_the_heartbeat_beats_while_the_main_loop_is_held_and_stops_when_told():
    sent, held = [], threading.Event()
    beat = Heartbeat(lambda: (float("-inf"), {"phase": 2}), lambda t, v: sent.append((t, dict(v))),
                     period_s=0.05)
    beat.start()
    deadline = time.monotonic() + 30.0
    while len(sent) < 4 and time.monotonic() < deadline:   # the "main loop" is held meanwhile
        held.wait(0.01)
    beat.stop()
    n = len(sent)
    assert n >= 4 and sent[0] == (0.0, {"phase": 2})       # no device time yet: stamped 0
    time.sleep(0.2)
    assert len(sent) == n


def test_a_failing_status_does_not_end_the_heartbeat():
    calls = []

    def values():
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("a counter changed under us")
        return 1.0, {}

    beat = Heartbeat(values, lambda t, v: None, period_s=0.02)
    beat.start()
    deadline = time.monotonic() + 30.0
    while beat.sent < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    beat.stop()
    assert beat.sent >= 2


def test_boot_ids_differ():
    assert len({new_boot_id() for _ in range(20)}) > 1
