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


def test_the_queue_is_bounded_in_bytes_and_what_it_drops_is_counted():
    link = Downlink("127.0.0.1:0", max_bytes=50_000)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        for i in range(100):                      # 100 kB sent, nobody reading: half of it must go
            tx.sendto(i.to_bytes(4, "big") * 250, link.address)
        deadline = time.monotonic() + 10.0
        while link.overflowed + link.pending() < 100 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert link.queued_bytes <= 50_000 and link.overflowed == 50 and link.overflowed_bytes == 50_000
        got = link.receive()
        assert [int.from_bytes(g[:4], "big") for g in got] == list(range(50, 100))   # the newest kept
        assert link.queued_bytes == 0
    finally:
        tx.close()
        link.close()


def test_with_a_source_set_datagrams_from_other_hosts_are_refused_unread():
    link = Downlink("127.0.0.1:0", allow_from="127.0.0.1")
    try:
        for source in ("127.0.0.3", "127.0.0.1"):
            tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            tx.bind((source, 0))
            tx.sendto(source.encode(), link.address)
            tx.close()
        got, deadline = [], time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            got += link.receive()
            time.sleep(0.01)
        assert got == [b"127.0.0.1"] and link.refused_source == 1
        assert link.last_refused_from.startswith("127.0.0.3:")
    finally:
        link.close()
