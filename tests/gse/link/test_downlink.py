"""The downlink: loopback by default, a reader thread, nothing lost in a burst, clean close."""

import socket
import time

import pytest

from estimator.errors import ConfigError, PortError
from gse.link.downlink import DEFAULT_LISTEN, Downlink, parse_endpoint
from gse.link.uplink import Uplink, load_key


def test_default_binds_loopback_and_bad_addresses_are_refused():
    assert DEFAULT_LISTEN.startswith("127.0.0.1:")
    with pytest.raises(ConfigError, match="allowed 'host:port'"):
        parse_endpoint("localhost", "downlink address")
    with pytest.raises(PortError, match="cannot bind"):
        Downlink("192.0.2.1:0")


def test_a_burst_is_drained_by_the_reader_thread_and_nothing_is_lost():
    link = Downlink("127.0.0.1:0")
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for i in range(5000):
            tx.sendto(i.to_bytes(4, "big") * 100, link.address)
        got, deadline = [], time.monotonic() + 5.0
        while len(got) < 5000 and time.monotonic() < deadline:
            got += link.receive()
            time.sleep(0.01)
        assert [int.from_bytes(g[:4], "big") for g in got] == list(range(5000))
    finally:
        tx.close()
        link.close()
        link.close()


def test_the_uplink_needs_a_key_from_a_file_or_the_environment(tmp_path, monkeypatch):
    monkeypatch.delenv("ROVER_COMMAND_KEY", raising=False)
    assert load_key(None) is None
    with pytest.raises(ConfigError, match="no command key"):
        up = Uplink(None, "127.0.0.1:9")
        try:
            up.send("resume")
        finally:
            up.close()
    (tmp_path / "k").write_text("0f" * 31 + "00")
    (tmp_path / "k").chmod(0o600)
    assert load_key(str(tmp_path / "k")) == bytes([0x0F]) * 31 + b"\0"
    monkeypatch.setenv("ROVER_COMMAND_KEY", "ab" * 15 + "cd")
    assert load_key(None) == bytes([0xAB]) * 15 + b"\xcd"
    with pytest.raises(ConfigError, match="cannot be read"):
        load_key(str(tmp_path / "missing"))
