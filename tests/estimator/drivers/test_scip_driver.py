"""ScipDriver against the SCIP emulator (TCP and pty) and against crafted bytes on loop://."""

from __future__ import annotations

import numpy as np
import pytest

from estimator.drivers.scip_driver import ScipDriver, check_pp, split_block
from estimator.errors import DeviceError, DeviceTimeout, PortError
from estimator.protocols.scip import MdCommand, encode_scan_reply
from firmware_sim.backends import ScriptedLrf, ScriptedLrfConfig
from firmware_sim.faults import ScipFaults
from firmware_sim.ports import TcpServer
from firmware_sim.scip.sensor import ScipSensor
from tests.clocks import WallClock
from tests.devices import served_lrf
from tests.estimator.drivers.driver_fixtures import FakeMonotonic, poll_until

WRAP_S = 16777.216
"""The 24-bit millisecond counter wraps here."""


@pytest.fixture
def lrf(request, tmp_path):
    """A noisy scripted LRF behind a sensor on TCP (free port) and a pty, paced at speed 1.0."""
    t0_s, faults = getattr(request, "param", (0.0, ScipFaults()))
    clock = WallClock(t0_s)
    backend = ScriptedLrf(clock, ScriptedLrfConfig(noise_mm=7.0, seed=3))
    sensor = ScipSensor(backend, faults=faults)
    with served_lrf(sensor, clock, tmp_path) as (server, pty):
        yield backend, sensor, server, pty


def assert_lines_are_backends(lines, backend) -> None:
    for line in lines:
        truth = backend.line_at(line.t_s)
        assert abs(line.t_s - truth.t_s) < 1e-6
        assert np.array_equal(line.ranges_mm, truth.ranges_mm)


def test_stream_over_tcp_equals_backend(lrf):
    backend, _, server, _ = lrf
    with ScipDriver(server.url) as driver:
        assert driver.pp == {"AMIN": 0, "AMAX": 760, "AFRT": 380, "ARES": 1440, "SCAN": 1200}
        driver.start_stream()
        lines = poll_until(driver, 6)
    assert_lines_are_backends(lines, backend)
    assert np.allclose(np.diff([line.t_s for line in lines]), 0.05)
    assert len({int(line.ranges_mm.sum()) for line in lines}) == len(lines)  # the noise: each line its own
    assert driver.stats.lines == len(lines) and driver.stats.dropped_checksum == 0


def test_stream_over_pty_with_step_range_and_clusters(lrf):
    backend, _, _, pty = lrf
    driver = ScipDriver(pty.path)
    try:
        driver.open()
        driver.start_stream(100, 200, 4)
        lines = poll_until(driver, 3)
    finally:
        driver.close()
    for line in lines:
        full = backend.line_at(line.t_s).ranges_mm
        assert (line.first_step, line.cluster, len(line.ranges_mm)) == (100, 4, 26)
        assert np.array_equal(line.ranges_mm, [full[s:min(s + 4, 201)].min() for s in range(100, 201, 4)])


@pytest.mark.parametrize("lrf", [(WRAP_S - 0.45, ScipFaults())], indirect=True)
def test_device_time_unwrapped_across_24_bit_wrap(lrf):
    backend, _, server, _ = lrf
    with ScipDriver(server.url) as driver:
        driver.start_stream()
        lines = poll_until(driver, 14)
    stamps = [line.t_s for line in lines]
    assert min(stamps) < WRAP_S <= max(stamps)
    assert np.allclose(np.diff(stamps), 0.05)
    assert_lines_are_backends(lines, backend)


@pytest.mark.parametrize("lrf", [(0.0, ScipFaults(corrupt_prob=0.5, seed=5))], indirect=True)
def test_corrupted_scans_from_emulator_never_passed_on(lrf):
    backend, sensor, server, _ = lrf
    with ScipDriver(server.url) as driver:
        driver.start_stream()
        lines = poll_until(driver, 10)
    assert_lines_are_backends(lines, backend)
    s = driver.stats
    assert sensor.faults.corrupted > 0
    assert s.dropped_checksum + s.dropped_truncated + s.dropped_status + (s.garbage_bytes > 0) > 0


def test_silent_device_restarts_stream(lrf):
    backend, sensor, server, _ = lrf
    driver = ScipDriver(server.url, timeout_s=0.3)
    try:
        driver.open()
        driver.start_stream()
        poll_until(driver, 2)
        sensor.set_laser(False)  # the stream stops, the sensor goes silent
        lines = poll_until(driver, 4, max_polls=300)
        assert sensor.laser_on  # BM again after the restart
    finally:
        driver.close()
    assert driver.stats.timeouts >= 1 and driver.stats.reconnects >= 1
    assert not sensor.laser_on  # close sent QT
    assert_lines_are_backends(lines, backend)


def test_vanished_tcp_port_reconnects_and_resumes(lrf):
    backend, sensor, server, _ = lrf
    driver = ScipDriver(server.url, timeout_s=2.0, backoff_s=(0.02, 0.1))
    second = None
    try:
        driver.open()
        driver.start_stream()
        poll_until(driver, 2)
        port = server.port
        server.stop()
        for _ in range(20):
            assert driver.poll() == []
        assert driver.stats.port_losses == 1 and driver.port is None
        second = TcpServer(sensor.tcp_factory(), port=port).start()
        lines = poll_until(driver, 3)
    finally:
        driver.close()
        if second is not None:
            second.stop()
    assert driver.stats.reconnects >= 1
    assert_lines_are_backends(lines, backend)


def test_unopenable_port_names_device_and_url():
    with pytest.raises(PortError, match=r"lrf.*/nonexistent/lrf\.pty"):
        ScipDriver("/nonexistent/lrf.pty").open()
    with pytest.raises(PortError, match=r"front-lrf.*socket://127\.0\.0\.1:1"):
        ScipDriver("socket://127.0.0.1:1", name="front-lrf").open()


def test_device_that_never_answers_times_out_and_closes():
    driver = ScipDriver("loop://", command_timeout_s=0.1)
    with pytest.raises(DeviceTimeout, match="QT"):
        driver.open()
    assert driver.port is None


def test_pp_check_refuses_missing_and_insane_values():
    good = {"AMIN": "0", "AMAX": "760", "AFRT": "380", "ARES": "1440", "SCAN": "1200"}
    assert check_pp(good)["AFRT"] == 380
    with pytest.raises(DeviceError, match="ARES"):
        check_pp({k: v for k, v in good.items() if k != "ARES"})
    with pytest.raises(DeviceError, match="not sane"):
        check_pp({**good, "AFRT": "900"})


# --- crafted bytes on loop:// ----------------------------------------------------------------------
MD = MdCommand(start=0, end=760, cluster=1, scans=0)


def scan_bytes(t_ms: int, seed: int = 0) -> tuple[bytes, np.ndarray]:
    ranges = np.random.default_rng(seed).integers(100, 30000, 761)
    return encode_scan_reply(MD, t_ms, ranges, remaining=0), ranges


@pytest.fixture
def loop_driver():
    """A driver streaming on loop:// (its own command echo removed), with a hand-moved watchdog clock."""
    driver = ScipDriver("loop://", monotonic=FakeMonotonic())
    driver.open(handshake=False)
    driver.start_stream()
    driver.port.reset_input_buffer()
    yield driver
    driver.close()


def feed(driver: ScipDriver, data: bytes, chunk: int = 2048) -> list:
    """Write bytes into the loop (it holds 4096) and poll after each chunk."""
    lines = []
    for i in range(0, len(data), chunk):
        driver.port.write(data[i:i + chunk])
        lines += driver.poll()
    return lines


def test_loop_good_scan_and_chunked_delivery(loop_driver):
    raw, ranges = scan_bytes(1234)
    lines = feed(loop_driver, b"MD0000076001000\n00P\n\n" + raw)
    assert len(lines) == 1 and lines[0].t_s == 1.234 and np.array_equal(lines[0].ranges_mm, ranges)
    raw2, ranges2 = scan_bytes(1284, seed=1)
    got = feed(loop_driver, raw2, chunk=37)
    assert len(got) == 1 and got[0].t_s == 1.284 and np.array_equal(got[0].ranges_mm, ranges2)


def test_loop_corrupted_checksum_dropped(loop_driver):
    raw, _ = scan_bytes(100)
    bad = bytearray(raw)
    bad[raw.index(b"\n", 30) + 10] ^= 0x01  # a data character of the first data line
    good, ranges = scan_bytes(150, seed=2)
    lines = feed(loop_driver, bytes(bad) + good)
    assert [line.t_s for line in lines] == [0.15] and np.array_equal(lines[0].ranges_mm, ranges)
    assert loop_driver.stats.dropped_checksum == 1 and loop_driver.stats.lines == 1


def test_loop_truncated_frame_dropped(loop_driver):
    raw, _ = scan_bytes(100)
    good, _ = scan_bytes(150, seed=2)
    lines = feed(loop_driver, raw[:1000] + good)
    assert [line.t_s for line in lines] == [0.15]
    assert loop_driver.stats.dropped_truncated == 1 and loop_driver.stats.dropped_checksum == 0


def test_loop_merged_frames_both_decoded(loop_driver):
    a, ra = scan_bytes(100, seed=1)
    b, rb = scan_bytes(150, seed=2)
    c, rc = scan_bytes(200, seed=3)
    lines = feed(loop_driver, a + b[:-1] + c)  # b lost its final LF: b and c in one block
    assert [line.t_s for line in lines] == [0.1, 0.15, 0.2]
    for line, r in zip(lines, (ra, rb, rc), strict=True):
        assert np.array_equal(line.ranges_mm, r)


def test_loop_garbage_counted_and_dropped(loop_driver):
    raw, ranges = scan_bytes(100)
    lines = feed(loop_driver, b"\x00\xffjunk" + raw + b"xx\n\n")
    assert len(lines) == 1 and np.array_equal(lines[0].ranges_mm, ranges)
    assert loop_driver.stats.garbage_bytes == 6 + 4  # the head, and 'xx' with its LF LF


def test_loop_24_bit_wrap_unwrapped(loop_driver):
    stamps = [(1 << 24) - 60, (1 << 24) - 10, 40]
    lines = feed(loop_driver, b"".join(scan_bytes(t)[0] for t in stamps))
    assert [line.t_s for line in lines] == [16777.156, 16777.206, 16777.256]


def test_loop_unstable_status_dropped(loop_driver):
    lines = feed(loop_driver, b"MD0000076001000\n0Mm\n\n")
    assert lines == [] and loop_driver.stats.dropped_status == 1


def test_split_block_finds_each_echo():
    head, pieces = split_block(b"zzMD1\nxMD2", b"MD")
    assert head == 2 and pieces == [b"MD1\nx", b"MD2"]
    assert split_block(b"QT\n00P", b"MD") == (0, [b"QT\n00P"])


@pytest.mark.parametrize("lrf", [(0.0, ScipFaults())], indirect=True)
def test_with_block_opens_and_closes_the_port_even_on_an_error(lrf):
    _, _, server, _ = lrf
    with pytest.raises(RuntimeError, match="inside"), ScipDriver(server.url) as driver:
        assert driver.port is not None and driver.pp["AMAX"] == 760
        raise RuntimeError("inside")
    assert driver.port is None
