"""The ground tool's window for the UI tests: made, shown and closed in one place."""

import socket

import pytest

KEY = bytes(range(32))
"""The command key of the UI tests' uplinks."""


@pytest.fixture
def open_window(qtbot):
    """A factory: ``open_window(size=(w, h), **MainWindow options)`` shows a window, closed after the test."""
    from gse.ui.window import MainWindow

    opened = []

    def make(size=None, **options):
        w = MainWindow(**options)
        qtbot.addWidget(w)
        if size is not None:
            w.resize(*size)
        w.show()
        opened.append(w)
        return w

    yield make
    for w in opened:
        w.close()


@pytest.fixture
def rover():
    """A UDP socket on loopback standing for the rover's command port (5 s timeout)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(5.0)
    yield sock
    sock.close()
