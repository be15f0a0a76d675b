"""Recordings for the GSE tests: a synthetic drive encoded with the interface document, written with
the project's own MCAP writer (the real slip_ramp recording is made by ``rover-bench run``)."""

import math
from pathlib import Path

import numpy as np

from estimator.protocols.recording import BENCH, TELEMETRY, TRUTH, RecordingWriter
from estimator.protocols.telemetry.examples import pkt

THRESHOLDS = {1: 0.3, 2: 0.5, 3: 0.9}


def synthetic_drive(duration_s: float = 12.0, rate_hz: float = 20.0, seed: int = 0):
    """(onboard t, topic, packet bytes) of a drive whose slip ramps 0 -> 1, with its alarm events."""
    rng = np.random.default_rng(seed)
    out, level, alarm_id = [], 0, 0
    n = int(duration_s * rate_hz)
    for i in range(n):
        t = 100.0 + i / rate_hz
        true_slip = min(1.0, max(0.0, (t - 102.0) / 8.0))
        slip = float(np.clip(true_slip + rng.normal(0, 0.01), 0, 1))
        for lvl in (1, 2, 3):
            if lvl > level and slip >= THRESHOLDS[lvl]:
                out.append((t, TELEMETRY, pkt("alarm_event", t, alarm_id=alarm_id, level=lvl,
                                              previous_level=level, value=slip, threshold=THRESHOLDS[lvl],
                                              sigma=0.01)))
                level, alarm_id = lvl, alarm_id + 1
        travel = 0.02 * (t - 100.0) * (1 - true_slip / 2)
        out.append((t, TELEMETRY, pkt("estimator_state", t, seq=i % 16384, line_index=i, slip=slip,
                                      slip_sigma=0.01, travel_m=0.001 * (1 - true_slip), travel_cmd_m=0.001,
                                      filter_travel_m=travel,
                                      alarm_level=level)))
        out.append((t, TELEMETRY, pkt("attitude", t, pitch_rad=math.radians(2 * math.sin(t)),
                                      tilt_rad=math.radians(40), x_m=0.0, y_m=travel)))
        out.append((t, TELEMETRY, pkt("scan_lines", t, received=i + 1, accepted=i + 1, processed=i)))
        if i % 10 == 0:
            heights = (100 * np.sin(np.arange(256) / 9.0)).astype(int).tolist()
            out.append((t, TELEMETRY, pkt("reconstruction_tile", t, tile_ix=i // 40 - 1, tile_iy=i // 10 % 4,
                                          cell_m=0.02, heights_mm=heights)))
            out.append((t, TRUTH, pkt("sim_truth", t, true_slip=true_slip, true_travel_m=travel)))
    t_end = 100.0 + duration_s
    out.append((t_end, BENCH, pkt("scenario_criterion", t_end, index=0, passed=1, measured=0.02,
                                  text="slip RMSE after 3 s")))
    out.append((t_end, BENCH, pkt("scenario_verdict", t_end, passed=1, criteria=1, failed=0)))
    return out


def write_recording(path: Path, items, speed: float = 1.0) -> Path:
    """An MCAP recording with each packet logged at its onboard time / speed (ns)."""
    writer = RecordingWriter(path)
    for t, topic, data in items:
        writer.add(topic, data, log_time_ns=int(t / speed * 1e9))
    writer.close()
    return path
