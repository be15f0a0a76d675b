"""A reference map that improves as the rover drives: confident moving lines fused into the standing map.

The standing sweep's map carries an error that is correlated over the strip a nodding sensor sees
(docs/results/slip.md): every line matched in that strip is pulled the same way. A moving line whose
match is confident (its sigma small), consistent with the odometry (its travel within the commanded
one, slip in [0, 1] give or take its noise) and with the slip filter (not gated, its innovation small,
no jump or new lock found around it) is placed on the map with its fitted pose (travel, height,
pitch, roll, yaw) and its points are fused into the grid nodes it hits, ahead of the rover:

    z = (w0 z0 + W zbar) / (w0 + W)        w0 = 1 / map_sigma^2,  W = min(sum w, cap x w0)

with zbar the weighted mean of the fused points at the node (each point splatted to the four
corners of its cell by its bilinear fractions, weighted 1 / (point_sigma^2 + (sigma_y dz/dy)^2)). A
node whose fused mean disagrees with the standing height by more than ``disagree_sigmas`` times the
difference's sigma keeps the standing height (a wrong line cannot move the map far), and the cap keeps
the standing map's say at every node. Nodes the standing map left empty stay empty. Only the cells
around the changed nodes are recomputed (``ReferenceMap.set_nodes``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from estimator.slip.matchers.dense_fit import rotation
from estimator.slip.reference.refmap import ReferenceMap, smooth_line
from estimator.slip.travel_estimate import TravelEstimate
from estimator.validation import Validated, choice, flag, integer, number


@dataclass(frozen=True)
class MapFusionConfig(Validated):
    """Which moving lines are fused into the reference map, and how much each node may move."""

    enabled: bool = flag(False, doc="fuse confident moving lines into the reference map ahead of the rover")
    max_sigma_m: float = number(0.003, 0.0, None, lo_open=True,
                                doc="a line is fused only when its match's sigma_y is at most this")
    max_innovation_sigmas: float = number(2.0, 0.0, None, lo_open=True,
                                          doc="nor when its slip filter innovation exceeds this many sigma")
    travel_tolerance_m: float = number(0.005, 0.0, None,
                                       doc="nor when its travel leaves [0, commanded] by this + 3 sigma")
    quiet_s: float = number(1.0, 0.0, None, doc="no line is fused this long after a slip jump or a new lock")
    point_sigma_m: float = number(0.003, 0.0, None, lo_open=True, doc="height std of one fused point")
    map_sigma_m: float = number(0.002, 0.0, None, lo_open=True, doc="height std of a standing map node")
    weight_cap: float = number(4.0, 0.0, None, lo_open=True,
                               doc="a node's fused weight is at most this times its standing weight")
    disagree_sigmas: float = number(2.0, 0.0, None, lo_open=True,
                                    doc="a node whose fused mean is further than this many sigma from the "
                                        "standing height keeps the standing height")
    ahead_m: float = number(0.3, 0.0, None, doc="only points at least this far ahead of the rover are fused")
    smooth_points: int = integer(1, 0, doc="points of the along-line smoothing before fusing (1: none; "
                                            "the matcher's 9 bias the heights on curved ground as the map's)")
    register: str = choice("filter", ("filter", "match"),
                           doc="where a fused line is placed along the track: the slip filter's position "
                               "(its error averaged over the strips of the last seconds) or its own match's")


@dataclass(frozen=True)
class FusionGate:
    """What the travel stage knows of a line when it decides whether to fuse it."""

    d_cmd_m: float
    """The commanded travel since the previous valid line."""
    innovation_sigmas: float
    """The slip filter's innovation over its sigma (NaN: the filter did not correct with the line)."""
    rejected: bool
    """The filter gated the line out."""
    quiet: bool
    """No slip jump or new lock within ``quiet_s``."""
    filter_y_m: float = math.nan
    """The slip filter's position after the line, in the map's Y (NaN: not known)."""
    filter_sigma_m: float = math.nan
    """Its std."""


def fusion_reason(est: TravelEstimate, gate: FusionGate, cfg: MapFusionConfig) -> str:
    """Why a line is not fused ("" when it is)."""
    if not est.valid or est.attitude is None or not math.isfinite(est.z_m):
        return "no fitted pose"
    if est.sigma_m > cfg.max_sigma_m:
        return "match not confident"
    if gate.rejected or not gate.innovation_sigmas <= cfg.max_innovation_sigmas:
        return "inconsistent with the slip filter"
    tol = cfg.travel_tolerance_m + 3.0 * est.sigma_m
    lo, hi = sorted((0.0, gate.d_cmd_m))
    if not lo - tol <= est.d_m <= hi + tol:
        return "inconsistent with the odometry"
    if not gate.quiet:
        return "a slip jump or new lock nearby"
    placed = math.isfinite(gate.filter_y_m) and math.isfinite(gate.filter_sigma_m)
    if cfg.register == "filter" and not placed:
        return "no filter position"
    return ""


def line_on_map(points: np.ndarray, est: TravelEstimate, x_m: float, smooth_points: int,
                y_m: float | None = None) -> np.ndarray:
    """The line's valid points (N, 3) placed on the map by the match: turned by its attitude fit and
    shifted by its x, travel (or ``y_m``) and height (the dense matcher's model, dense_fit)."""
    p = np.asarray(points, dtype=float)
    p = p[np.isfinite(p).all(axis=1)]
    p = smooth_line(p, smooth_points)
    att = est.attitude
    assert att is not None
    q: np.ndarray = p @ rotation(att.pitch_rad, att.roll_rad, att.yaw_rad).T
    q += np.array([x_m, est.y_m if y_m is None else y_m, est.z_m])
    return q


class MapFusion:
    """The standing map's heights beside the fused points' weighted sums; fuses lines into the map."""

    def __init__(self, refmap: ReferenceMap, config: MapFusionConfig) -> None:
        self.refmap = refmap
        self.config = config
        self.standing = np.array(refmap.grid)
        """The standing sweep's heights (NaN: empty), kept for the disagreement test."""
        self._w = np.zeros(self.standing.shape)
        self._wz = np.zeros(self.standing.shape)
        self.fused_lines = 0
        self.skipped: dict[str, int] = {}

    def consider(self, points: np.ndarray, est: TravelEstimate, x_m: float, gate: FusionGate) -> bool:
        """Fuse the line when the gate lets it through; True when it was fused."""
        why = fusion_reason(est, gate, self.config)
        if why:
            self.skipped[why] = self.skipped.get(why, 0) + 1
            return False
        if self.config.register == "filter":
            y, sigma = gate.filter_y_m, gate.filter_sigma_m
        else:
            y, sigma = est.y_m, est.sigma_m
        self.fuse(line_on_map(points, est, x_m, self.config.smooth_points, y), sigma, y)
        return True

    def fuse(self, pts: np.ndarray, sigma_y_m: float, rover_y_m: float) -> tuple[int, int, int, int] | None:
        """Fuse map-frame points (N, 3) of one line matched with sigma_y; the node block changed or None."""
        cfg, m = self.config, self.refmap
        pts = pts[pts[:, 1] >= rover_y_m + cfg.ahead_m]
        c = m.config.cell_m
        nx, ny = m.gx.size, m.gy.size
        fx = (pts[:, 0] - m.gx[0]) / c
        fy = (pts[:, 1] - m.gy[0]) / c
        inside = (fx >= 0) & (fx < nx - 1) & (fy >= 0) & (fy < ny - 1)
        if not inside.any():
            return None
        fx, fy, z = fx[inside], fy[inside], pts[inside, 2]
        ix, iy = fx.astype(np.intp), fy.astype(np.intp)
        tx, ty = fx - ix, fy - iy
        _, _, hy = m.height_grad(pts[inside, 0], pts[inside, 1])
        var = cfg.point_sigma_m ** 2 + (sigma_y_m * np.nan_to_num(hy)) ** 2
        i0, j0 = int(ix.min()), int(iy.min())
        bw, bh = int(ix.max()) - i0 + 2, int(iy.max()) - j0 + 2
        w_blk = np.zeros(bw * bh)
        wz_blk = np.zeros(bw * bh)
        for di, dj, b in ((0, 0, (1 - tx) * (1 - ty)), (1, 0, tx * (1 - ty)),
                          (0, 1, (1 - tx) * ty), (1, 1, tx * ty)):
            k = (ix - i0 + di) * bh + (iy - j0 + dj)
            w = b / var
            w_blk += np.bincount(k, w, bw * bh)
            wz_blk += np.bincount(k, w * z, bw * bh)
        blk = (slice(i0, i0 + bw), slice(j0, j0 + bh))
        self._w[blk] += w_blk.reshape(bw, bh)
        self._wz[blk] += wz_blk.reshape(bw, bh)
        m.set_nodes(i0, j0, self.heights(blk))
        self.fused_lines += 1
        return i0, i0 + bw, j0, j0 + bh

    def heights(self, blk: tuple[slice, slice]) -> np.ndarray:
        """The fused heights of a node block: standing and fused means weighted, capped and checked."""
        cfg = self.config
        z0 = self.standing[blk]
        w = self._w[blk]
        have = (w > 0) & np.isfinite(z0)
        zbar = np.where(have, self._wz[blk] / np.where(have, w, 1.0), 0.0)
        w0 = 1.0 / cfg.map_sigma_m ** 2
        w_eff = np.minimum(w, cfg.weight_cap * w0)
        sd = np.sqrt(cfg.map_sigma_m ** 2 + 1.0 / np.where(have, w, 1.0))
        agree = have & (np.abs(zbar - np.where(have, z0, 0.0)) <= cfg.disagree_sigmas * sd)
        fused = (w0 * z0 + w_eff * zbar) / (w0 + w_eff)
        return np.where(agree, fused, z0)

    def summary(self) -> dict[str, object]:
        """Lines fused, lines skipped by reason and the nodes changed (for summaries and benchmarks)."""
        changed = np.isfinite(self.standing) & (self.refmap.grid != self.standing)
        return {"fused_lines": self.fused_lines, "skipped": dict(self.skipped),
                "nodes_changed": int(changed.sum())}
