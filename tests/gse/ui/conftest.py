"""The ground tool's window for the UI tests: made, shown and closed in one place."""

import pytest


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
