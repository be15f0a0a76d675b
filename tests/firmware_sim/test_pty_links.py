"""A pty's stable name (PtyPort with link_name, as `rover-bench devices --pty-dir` uses it): made
atomically, replaced by the next start, removed on stop only while it still points at this port."""

from __future__ import annotations

import os
import threading

from firmware_sim.can.bus import CanBus
from firmware_sim.can.slcan_adapter import SlcanAdapter
from firmware_sim.ports import PtyPort


def _port(folder) -> PtyPort:
    return PtyPort(folder, "can", SlcanAdapter(CanBus()).connect, link_name="can")


def test_the_link_names_the_slave_and_goes_with_the_port(tmp_path):
    port = _port(tmp_path).start()
    try:
        assert port.path == str(tmp_path / "can")
        assert os.readlink(tmp_path / "can") == port.device and port.device.startswith("/dev/pts/")
    finally:
        port.stop()
    assert list(tmp_path.iterdir()) == [] and port.device == ""


def test_a_later_start_owns_the_link_and_the_name_never_vanishes(tmp_path):
    first = _port(tmp_path).start()
    missing, done = [], threading.Event()

    def watch() -> None:
        while not done.is_set():
            if not os.path.lexists(tmp_path / "can"):
                missing.append(1)

    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        second = _port(tmp_path).start()
    finally:
        done.set()
        watcher.join()
    try:
        assert not missing, "the name was briefly missing while the link was replaced"
        assert os.readlink(tmp_path / "can") == second.device != first.device
        first.stop()
        assert os.readlink(tmp_path / "can") == second.device, "a stop leaves a link it no longer owns"
    finally:
        first.stop()
        second.stop()
    assert list(tmp_path.iterdir()) == []
