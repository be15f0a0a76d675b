"""What the onboard program tells the ground: packet field values from its lines, records, alarms, counters.

Called by the main loop: ``line`` for each processed scan line (attitude, latest profile, changed
height-map tiles), ``record`` for each moving line's travel/slip record (estimator state, one
alarm event per level change), ``tick`` with the latest device time (scan-line accounting and
device health every ``health_period_s`` of device time). Times are device time only.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from estimator.mapping.pipeline import LineResult
from estimator.onboard.ground.link import Downlink
from estimator.onboard.ports import OnboardStatus
from estimator.protocols.telemetry import MISSING_I16, PHASES, PROFILE_POINTS, TILE_CELLS
from estimator.protocols.telemetry.definitions import TILE_INDEX_LIMIT
from estimator.slip.alarms import Level
from estimator.slip.travel import TravelRecord

CELL_M = 0.02
"""Height-map cell of the terrain view's tiles."""
MAX_TILES_PER_LINE = 1
_PHASE_CODE = {v: k for k, v in PHASES.items()}


def _mm(values: np.ndarray) -> np.ndarray:
    out = np.round(np.asarray(values, float) * 1000.0)  # -inf/NaN: no value
    return np.where(np.isfinite(out), np.clip(out, -32767, 32767), MISSING_I16).astype(np.int64)


def profile_values(points: np.ndarray) -> dict[str, Any]:
    """scan_profile fields: up to PROFILE_POINTS points evenly picked from a line's (N, 3) points."""
    pts = np.asarray(points, float).reshape(-1, 3)
    if len(pts) > PROFILE_POINTS:
        pts = pts[np.linspace(0, len(pts) - 1, PROFILE_POINTS).round().astype(int)]
    cols = np.full((PROFILE_POINTS, 3), MISSING_I16, np.int64)
    cols[:len(pts)] = _mm(pts)
    return {"n_points": len(pts), "x_mm": tuple(cols[:, 0]), "y_mm": tuple(cols[:, 1]),
            "z_mm": tuple(cols[:, 2])}


class TileMap:
    """The highest point per CELL_M cell, in TILE_CELLS x TILE_CELLS tiles; remembers changed tiles."""

    def __init__(self) -> None:
        self.tiles: dict[tuple[str, int, int], np.ndarray] = {}
        self.dirty: list[tuple[str, int, int]] = []
        self.outside = 0
        """Tiles (per line) left out: their indices lie beyond the document's TILE_INDEX_LIMIT."""

    def add(self, phase: str, points: np.ndarray) -> None:
        """Fold a line's points into the tiles of its phase."""
        pts = np.asarray(points, float).reshape(-1, 3)
        pts = pts[np.isfinite(pts).all(axis=1)]
        cells = np.floor(pts[:, :2] / CELL_M).astype(np.int64)
        tiles, local = np.divmod(cells, TILE_CELLS)
        keys, inverse = np.unique(tiles, axis=0, return_inverse=True)
        for k, (tx, ty) in enumerate(keys):
            if not max(-tx - 1, tx, -ty - 1, ty) < TILE_INDEX_LIMIT:   # both in -LIMIT..LIMIT-1
                self.outside += 1         # beyond the interface document's map extent: never sent
                continue
            key = (phase, int(tx), int(ty))
            tile = self.tiles.get(key)
            if tile is None:
                tile = self.tiles[key] = np.full((TILE_CELLS, TILE_CELLS), -np.inf)
            sel = inverse.ravel() == k
            before = tile.copy()
            np.maximum.at(tile, (local[sel, 1], local[sel, 0]), pts[sel, 2])
            if key not in self.dirty and not np.array_equal(before, tile):
                self.dirty.append(key)

    def take(self, n: int) -> list[dict[str, Any]]:
        """Field values of up to ``n`` changed tiles (oldest change first)."""
        out: list[dict[str, Any]] = []
        while self.dirty and len(out) < n:
            phase, ix, iy = self.dirty.pop(0)
            out.append({"phase": _PHASE_CODE[phase], "tile_ix": ix, "tile_iy": iy, "cell_m": CELL_M,
                        "heights_mm": tuple(_mm(self.tiles[(phase, ix, iy)]).ravel())})
        return out


class TelemetryOut:
    """Turns the onboard's results into packets on a Downlink."""

    def __init__(self, link: Downlink, health_period_s: float = 1.0, tiles: bool = True) -> None:
        self.link = link
        self.period_s = health_period_s
        self.tiles = TileMap() if tiles else None
        self.alarms_sent = 0
        self.level = Level.NONE
        self._next_health_s = -math.inf

    def line(self, phase: str, result: LineResult) -> None:
        """Attitude, profile and changed tiles of one processed line."""
        a, p = result.attitude, result.pose.position
        self.link.send("attitude", result.t_s, {
            "roll_rad": a.roll, "pitch_rad": a.pitch, "yaw_rad": a.yaw, "tilt_rad": result.tilt_rad,
            "x_m": p[0], "y_m": p[1], "z_m": p[2], "attitude_changed": int(result.attitude_changed)})
        self.link.send("scan_profile", result.t_s, profile_values(result.points_compensated))
        if self.tiles is not None:
            self.tiles.add(phase, result.points_compensated)
            for values in self.tiles.take(MAX_TILES_PER_LINE):
                self.link.send("reconstruction_tile", result.t_s, values)

    def record(self, rec: TravelRecord, persist_s: float) -> None:
        """Alarm events (one per level change), then the estimator state of one moving line."""
        for alarm in rec.alarms:
            self.link.send("alarm_event", alarm.t_s, {
                "alarm_id": self.alarms_sent % 0xFFFF, "level": int(alarm.level),
                "previous_level": int(self.level), "value": alarm.value, "threshold": alarm.threshold,
                "sigma": alarm.sigma, "persist_s": persist_s})
            self.alarms_sent += 1
            self.level = alarm.level
        tr, sl = rec.travel, rec.slip
        reason = "" if tr.valid and sl.valid else (sl.reason or tr.reason)
        self.link.send("estimator_state", rec.t_s, {
            "line_index": rec.index, "phase": _PHASE_CODE["moving"], "travel_m": tr.d_m,
            "travel_sigma_m": tr.sigma_m, "travel_valid": int(tr.valid), "travel_cmd_m": rec.d_cmd_m,
            "speed_cmd_mps": rec.v_cmd_mps, "slip": sl.slip, "slip_sigma": sl.sigma,
            "slip_valid": int(sl.valid),
            "slip_raw": sl.slip_raw, "filter_v_mps": sl.v_mps, "filter_travel_m": sl.travel_m,
            "filter_rejected": int(sl.rejected), "alarm_level": int(self.level),
            "reason": reason.encode("ascii", "replace")[:24].decode("ascii")})

    def due(self, t_s: float) -> bool:
        """True when the periodic packets are due at device time ``t_s`` (then the next is scheduled)."""
        if not math.isfinite(t_s) or t_s < self._next_health_s:
            return False
        self._next_health_s = t_s + self.period_s
        return True

    def counters(self, t_s: float, lines: dict[str, Any], health: dict[str, Any]) -> None:
        """The scan-line accounting and device health packets at device time ``t_s``."""
        self.link.send("scan_lines", t_s, lines)
        self.link.send("device_health", t_s, {**health, "packets_sent": self.link.sent,
                                              "send_errors": self.link.send_errors})


def line_counters(status: OnboardStatus) -> dict[str, Any]:
    """Fields of the scan_lines packet from the app's counters."""
    stats, c = status.pipeline, status.counters
    dropped = sum(stats.get(k, 0) for k in ("dropped_early", "dropped_overflow", "dropped_at_flush",
                                             "dropped_data_gap"))
    rejected = {"outside_sweeps": c.lines_outside_sweeps, "pipeline_drop": dropped,
                "scanning_off": c.lines_scanning_off}
    last = max(rejected, key=lambda k: rejected[k]) if any(rejected.values()) else ""
    return {"received": c.lines_received, "accepted": c.lines_fed,
            "processed": stats.get("lines", 0), "rejected_outside_sweeps": rejected["outside_sweeps"],
            "rejected_dropped": dropped, "rejected_scanning_off": rejected["scanning_off"],
            "lost": status.lines_lost, "out_of_order": status.lines_out_of_order, "last_reject_reason": last}


def health_counters(status: OnboardStatus) -> dict[str, Any]:
    """Fields of the device_health packet but the link's own (commands and packets: GroundLink's)."""
    lrf, can, acc = status.lrf_stats, status.can_stats, status.accounting
    return {"samples": status.counters.samples, "device_errors": status.counters.device_errors,
            "can_frames": can.get("frames", 0), "can_bad_frames": can.get("bad_frames", 0),
            "can_reconnects": can.get("reconnects", 0),
            "lrf_checksum_errors": lrf.get("dropped_checksum", 0) + lrf.get("dropped_truncated", 0),
            "lrf_reconnects": lrf.get("reconnects", 0),
            "wheels_stopped": int(status.wheels_held), "scanning": int(status.scanning),
            "faults": status.faults, "last_fault": status.last_fault[:24],
            "lines_emitted": acc.get("emitted", 0), "lines_used": acc.get("used", 0),
            "lines_rejected": sum(acc.get("rejected", {}).values())}
