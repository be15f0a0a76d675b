"""An example packet of every telemetry kind, encoded with the interface's own encoder.

Each kind's fields at a neutral value (DEFAULTS), any of them overridden: what the GSE's tests,
recordings and benchmarks feed the ground tool in place of a rover.
"""

from __future__ import annotations

import math

from estimator.protocols.telemetry.codec import encode_packet
from estimator.protocols.telemetry.definitions import PACKETS, PROFILE_POINTS, TILE_CELLS

DEFAULTS: dict[str, dict[str, object]] = {
    "estimator_state": dict(line_index=0, phase=4, travel_m=0.0, travel_sigma_m=0.005, travel_valid=1,
                            travel_cmd_m=0.0, speed_cmd_mps=0.02, slip=0.0, slip_sigma=0.02, slip_valid=1,
                            slip_raw=0.0, filter_v_mps=0.02, filter_travel_m=0.0, filter_rejected=0,
                            alarm_level=0, reason=""),
    "alarm_event": dict(alarm_id=0, level=1, previous_level=0, value=0.31, threshold=0.3, sigma=0.02,
                        persist_s=0.3),
    "attitude": dict(roll_rad=0.0, pitch_rad=0.0, yaw_rad=0.0, tilt_rad=0.7, x_m=0.0, y_m=0.0, z_m=0.0,
                     attitude_changed=0),
    "scan_lines": dict(received=0, accepted=0, processed=0, rejected_outside_sweeps=0, rejected_dropped=0,
                       rejected_scanning_off=0, lost=0, out_of_order=0, last_reject_reason=""),
    "reconstruction_tile": dict(phase=2, tile_ix=0, tile_iy=0, cell_m=0.02,
                                heights_mm=[0] * (TILE_CELLS * TILE_CELLS)),
    "scan_profile": dict(n_points=0, x_mm=[-32768] * PROFILE_POINTS, y_mm=[-32768] * PROFILE_POINTS,
                         z_mm=[-32768] * PROFILE_POINTS),
    "device_health": dict(samples=0, device_errors=0, can_frames=0, can_bad_frames=0, can_reconnects=0,
                          lrf_checksum_errors=0, lrf_reconnects=0, packets_sent=0, send_errors=0,
                          commands_accepted=0, commands_rejected=0, commands_refused_auth=0,
                          commands_refused_replay=0, commands_refused_malformed=0,
                          wheels_stopped=0, scanning=1,
                          faults=0, last_fault="", lines_emitted=0, lines_used=0, lines_rejected=0),
    "status": dict(boot_id=1, uptime_s=0.0, phase=0, wheels_stopped=0, scanning=1, lrf_age_s=math.nan,
                   amu_age_s=math.nan, motors_age_s=math.nan, busy_s=0.0),
    "alarm_acks": dict(first_id=0, count=0, acked=0),
    "command_reply": dict(command_apid=0x1C1, cmd_seq=1, accepted=1, reason=0, rejected_total=0, detail=""),
    "sim_truth": dict(true_slip=0.0, true_travel_m=0.0, x_m=0.0, y_m=0.0, z_m=0.0, roll_rad=0.0,
                      pitch_rad=0.0, yaw_rad=0.0),
    "scenario_progress": dict(scenario="slip_ramp", state=1, elapsed_s=0.0, duration_s=30.0),
    "scenario_verdict": dict(scenario="slip_ramp", passed=1, criteria=1, failed=0),
    "scenario_criterion": dict(index=0, passed=1, measured=math.nan, text="criterion"),
}
"""Each telemetry kind's field values when a test does not say otherwise."""
assert set(DEFAULTS) == {n for n, d in PACKETS.items() if d.kind == "tm"}, "a kind without defaults"


def pkt(name: str, t_s: float, seq: int = 0, **values: object) -> bytes:
    """One encoded packet of kind ``name`` at onboard time t_s, defaults overridden by values."""
    return encode_packet(name, t_s, {**DEFAULTS[name], **values}, seq)
