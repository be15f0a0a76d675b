"""A signal asks a run to stop: the first only sets the request the stepping loops check, a second raises at
once; outside ``handle_signals`` nothing is ever requested, and the previous handlers come back after."""

from __future__ import annotations

import os
import signal

import pytest

from scenarios.runners import stopping


def test_the_first_signal_asks_and_the_loops_check_raises_with_the_signal_and_its_exit_code():
    before = signal.getsignal(signal.SIGTERM)
    with stopping.handle_signals():
        stopping.check()  # nothing asked yet
        os.kill(os.getpid(), signal.SIGTERM)
        assert stopping.requested()
        with pytest.raises(stopping.RunStopped) as stopped:
            stopping.check()
        assert (stopped.value.name, stopped.value.exit_code) == ("SIGTERM", 143)
        assert str(stopped.value).startswith("signal: SIGTERM")
        with pytest.raises(stopping.RunStopped):  # a second signal: at once, wherever the main thread is
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGTERM) is before


def test_a_new_run_starts_with_no_request_and_sigint_is_130():
    with stopping.handle_signals():
        assert not stopping.requested() and stopping.received() is None
        os.kill(os.getpid(), signal.SIGINT)
        assert stopping.received().exit_code == 130
    with stopping.handle_signals():
        assert not stopping.requested()


def test_run_stopped_is_no_exception_a_runner_could_take_for_its_own_failure():
    assert not issubclass(stopping.RunStopped, Exception)
