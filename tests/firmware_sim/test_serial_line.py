"""A paced 115200-baud line on the LRF's pty: a full-rate MD stream overruns it, as on real hardware."""

from __future__ import annotations

import time

import pytest
import serial

from firmware_sim.backends import ConstantAmu, ScriptedLrf
from firmware_sim.devices import Backends, DeviceSet, DeviceSetConfig
from firmware_sim.pacer import Pacer
from firmware_sim.serial_line import SerialLine, SerialLineConfig

BAUD = 115_200
SECONDS = 2.0


def stream(tmp_path, wall_clock, command: bytes) -> tuple[int, SerialLine]:
    """Bytes received on the paced pty in SECONDS of an MD stream, and the line's counters."""
    backends = Backends(lrf=ScriptedLrf(wall_clock), amu=ConstantAmu(wall_clock, 0.0, 0.0, 0.0))
    config = DeviceSetConfig(lrf_tcp_port=0, lrf_line=SerialLineConfig(baud=BAUD, queue_bytes=4096))
    dev = DeviceSet(tmp_path, backends, config)
    endpoints = dev.start()
    pacer = Pacer(dev.tick, wall_clock).start()
    received = 0
    try:
        with serial.serial_for_url(endpoints["lrf_pty"], baudrate=BAUD, timeout=0.05) as port:
            port.write(command)
            time.sleep(0.3)  # the echo and first scans
            port.reset_input_buffer()
            t_end = time.monotonic() + SECONDS
            while time.monotonic() < t_end:
                received += len(port.read(65536))
            port.write(b"QT\n")
        line = next(p.line for p in dev._ports if getattr(p, "line", None) is not None and p.line.paced)
    finally:
        pacer.stop()
        dev.stop()
    return received, line


def test_full_rate_stream_overruns_a_115200_baud_line(tmp_path, wall_clock):
    received, line = stream(tmp_path, wall_clock, b"MD0000076001000\n")
    capacity = SECONDS * BAUD / 10
    assert received <= 1.15 * capacity, (received, capacity)  # the line carries no more than its baud
    assert received >= 0.7 * capacity, (received, capacity)  # and it is kept busy
    assert line.overrun_bytes > 0  # 2382 B x 20 Hz = 48 kB/s cannot fit: the UART queue overflows


def test_a_clustered_stream_fits_the_line(tmp_path, wall_clock):
    # cluster 5: 153 values, 459 data characters, about 520 bytes a scan: 10.4 kB/s < 11.5 kB/s
    received, line = stream(tmp_path, wall_clock, b"MD0000076005000\n")
    assert line.overrun_bytes == 0
    assert received >= 0.7 * SECONDS * 520 * 20


@pytest.mark.parametrize("baud, expected", [(115_200, 11_520.0), (0, 0.0)])
def test_line_throughput_is_baud_over_ten(baud, expected):
    assert SerialLineConfig(baud=baud).bytes_per_s == expected
