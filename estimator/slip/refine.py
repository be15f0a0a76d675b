"""Attitude refined by the scans: each moving line compensated with the roll and pitch its match fits.

The dense matcher fits, for every moving line, a correction of its attitude (pitch, roll, yaw)
and the rover's height against the standing reference map, each with a prior: the correction's
prior std is the attitude sensor's (``DenseConfig.attitude_error_deg``), so the fitted attitude
is the sensor and the scan fused by their sigmas. ``AttitudeRefiner`` turns each moving line by
the fitted roll and pitch correction (equation 1 with the refined attitude) and puts it at the
fitted height; its Y stays where odometry put it.

What the scan can observe: the line's attitude *relative to the standing map*. The map itself is
compensated with the standing sweep's mean attitude, so its own error (the sensor error averaged
over the sweep) is common to every refined line and stays. Roll shows as the slope of the line
across X. Pitch about the rover origin mostly lifts a line at distance D by D x pitch, as the
rover's height does, so the two are fitted together and both are applied: a line given the
refined pitch without its height would keep the part of the offset the fit put in the height.
A line without a fit (no points on the map) keeps the sensor's attitude.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol, runtime_checkable

import numpy as np

from estimator.errors import ConfigError
from estimator.geometry.frames import attitude_from_rotation, level_from_rover, rot_x, rot_y
from estimator.geometry.pairing import Attitude
from estimator.mapping.pipeline import LineResult
from estimator.slip.matchers.dense import DenseConfig
from estimator.slip.matching import MatchPrior
from estimator.slip.reference.refmap import LevelLine, ReferenceMap
from estimator.slip.travel import TravelConfig, TravelStage
from estimator.slip.travel_estimate import AttitudeFit


@runtime_checkable
class AttitudeFitter(Protocol):
    """A matcher that fits a line's attitude on its own (the dense one)."""

    def fit_attitude(self, line: LevelLine, refmap: ReferenceMap, prior: MatchPrior) -> AttitudeFit | None:
        """The attitude correction of ``line`` against ``refmap``, or None."""
        ...


def refine_config(attitude_sigma_deg: float = 1.0, average_standing: bool = True) -> TravelConfig:
    """The refinement's travel stage: dense, its attitude prior the sensor's 1-sigma error (deg)."""
    return TravelConfig(matcher="dense", matcher_config=DenseConfig(attitude_error_deg=attitude_sigma_deg),
                        average_standing=average_standing)


def refined_result(result: LineResult, fit: AttitudeFit, origin: np.ndarray) -> LineResult:
    """The line turned by the fit's roll and pitch correction about the rover and put at its height.

    The pose stays the odometry's (the slip stage's placement moves it along the track): the points about
    it take the turn and the fitted height's difference from the pose's.
    """
    lift = np.zeros(3)
    if np.isfinite(fit.z_m):
        lift[2] = float(origin[2]) + fit.z_m - float(result.pose.position[2])
    turn = rot_y(fit.roll_rad) @ rot_x(fit.pitch_rad)
    a = result.attitude
    roll, pitch, _ = attitude_from_rotation(turn @ level_from_rover(a.roll, a.pitch, 0.0))
    return dataclasses.replace(result, local_compensated=result.local_compensated @ turn.T + lift,
                               attitude=Attitude(float(roll), float(pitch), a.yaw))


class AttitudeRefiner:
    """Moving lines matched against the standing map and re-compensated with the fitted attitude.

    Its travel stage matches only (no slip filter, no alarms); ``reference``: the standing lines' map and
    origin when another stage has built them (the slip stage's), so that one sweep makes one map.
    """

    def __init__(self, standing: list[LineResult], config: TravelConfig | None = None,
                 reference: tuple[ReferenceMap, np.ndarray] | None = None) -> None:
        self.stage = TravelStage(standing, config or TravelConfig(), reference, slip=False)
        matcher = self.stage.matcher
        if not isinstance(matcher, AttitudeFitter):
            raise ConfigError("refine_attitude needs a matcher that fits the attitude ('dense'), "
                              f"not {self.stage.config.matcher!r}")
        self.fitter: AttitudeFitter = matcher
        self.refined = 0
        self.kept = 0

    def fit(self, result: LineResult) -> AttitudeFit | None:
        """The attitude fit of one moving line (from its travel match, else fitted on its own)."""
        rec = self.stage.update(result)
        if rec.travel.attitude is not None:
            return rec.travel.attitude
        line, prior = self.stage.last_line, self.stage.last_prior
        if line is None or prior is None:  # not reached: update() has just set them
            return None
        return self.fitter.fit_attitude(line, self.stage.refmap, prior)

    def refine(self, result: LineResult) -> LineResult:
        """One moving line with the scan-refined attitude (unchanged when no fit exists)."""
        fit = self.fit(result)
        if fit is None:
            self.kept += 1
            return result
        self.refined += 1
        return refined_result(result, fit, self.stage.origin)

    def run(self, moving: list[LineResult]) -> list[LineResult]:
        """Refine every moving line in time order."""
        return [self.refine(r) for r in sorted(moving, key=lambda r: r.t_s)]

    def summary(self) -> dict[str, int]:
        """How many moving lines were refined and how many kept the sensor's attitude."""
        return {"refined": self.refined, "kept_sensor_attitude": self.kept}



class StreamRefiner:
    """Lines of a run in time order: the reference sweep kept, then each moving line refined.

    The onboard program and the direct runner both feed it, so the two modes refine alike.
    """

    def __init__(self, config: TravelConfig | None = None) -> None:
        self.config = config or TravelConfig()
        self.reference: list[LineResult] = []
        self.refiner: AttitudeRefiner | None = None
        self._earlier = {"refined": 0, "kept_sensor_attitude": 0}
        self.no_map = 0
        self.no_map_reason = ""
        """Moving lines passed on unrefined because no reference map exists, and why."""

    def add(self, phase: str, result: LineResult) -> LineResult:
        """One line of a phase: a moving line comes back refined once a map exists; others as they are."""
        if phase == "reference":
            self.reference.append(result)
            return result
        if phase != "moving":
            return result
        if self.refiner is None and self.reference and not self.no_map_reason:
            try:
                self.refiner = AttitudeRefiner(self.reference, self.config)
            except ConfigError as exc:  # e.g. a reference sweep without a valid point: keep going unrefined
                self.no_map_reason = str(exc)
        if self.refiner is None:
            self.no_map += 1
            return result
        return self.refiner.refine(result)

    def new_reference(self) -> None:
        """Forget the reference map: the next reference lines build a new one (the counts go on)."""
        self._earlier = self._counts()
        self.reference = []
        self.refiner = None
        self.no_map_reason = ""

    def _counts(self) -> dict[str, int]:
        """Lines refined and kept, over every reference map so far."""
        now = {} if self.refiner is None else self.refiner.summary()
        return {k: v + now.get(k, 0) for k, v in self._earlier.items()}

    def summary(self) -> dict[str, int | str]:
        """Lines refined and lines kept with the sensor's attitude."""
        return {**self._counts(), "no_reference_map": self.no_map,
                "no_reference_map_reason": self.no_map_reason}
