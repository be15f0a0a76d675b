"""The onboard travel/slip stage and stuck-risk alarms: standing lines in, per-line travel/slip/alarms out.

The onboard program keeps the reference sweep's line results; from the first moving line it runs
estimator.slip.travel.TravelStage on every moving line (device time only, its own config) and writes
``travel_moving.npz``: one row per moving line (travel estimate with sigma and reason, commanded
travel and speed, slip with sigma and reason) and one row per alarm (time, level, value, threshold).
Each moving line goes to the map once estimator.slip.placement has placed it by the matcher's positions
around it (a fixed lag of the placement's half window); ``lines`` says which lines are ready.

With ``refine`` (the onboard's ``refine_attitude``) each moving line is first re-compensated with the
attitude its match fits (estimator.slip.refine), on the travel stage's reference map (one map from one
sweep), and the travel stage matches the refined line. The refinement's match is its own: the travel
stage's match of the unrefined line would serve both, but it moves the slip figures beyond their third
significant digit (measured on slip_steps with refine_attitude: slip_rmse 0.255 -> 0.262, stuck_delay_s
1.36 -> 1.46 s), so the refinement keeps its match and runs no slip filter or alarms of its own.

The reference map is built in a thread of its own (``ready``): on a loaded host the build takes seconds
(4-19 s measured at load 8-20 on 2 cores), and the app's loop goes on reading and watching its devices
meanwhile (a stall, the adapter's flags, a silence are noticed in time); the moving lines wait for it in
their order, so the results are those of a build in the loop.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from estimator.mapping.pipeline import LineResult
from estimator.onboard.atomic import savez_atomic
from estimator.onboard.config import OnboardConfig
from estimator.slip.alarms import Alarm, Level
from estimator.slip.filter import SlipEstimate
from estimator.slip.map_fusion import MapFusionConfig
from estimator.slip.placement import LinePlacer, PlacementConfig
from estimator.slip.refine import AttitudeRefiner
from estimator.slip.travel import TravelConfig, TravelRecord, TravelStage
from estimator.slip.travel_estimate import TravelEstimate

Ready = list[tuple[str, LineResult]]
"""(phase, line) pairs ready for the map, in time order."""
TRAVEL_FILE = "travel_moving.npz"
"""Per-line travel/slip records and alarms of the moving phase."""


def travel_config(cfg: OnboardConfig) -> TravelConfig:
    """The travel stage's configuration from the onboard config ([slip], [alarm], [estimator])."""
    s = cfg.slip
    return TravelConfig(matcher=s.matcher, slip_filter=s.filter, alarm=cfg.alarm,
                        alarm_max_sigma=s.alarm_max_sigma, average_standing=cfg.estimator.average_standing,
                        map_fusion=MapFusionConfig(enabled=s.map_fusion))


class OnboardSlip:
    """Reference lines kept, then every moving line through the travel stage (built at the first one)."""

    def __init__(self, config: TravelConfig, placement: PlacementConfig | None = None,
                 refine: TravelConfig | None = None) -> None:
        self.config = config
        self.placement = placement or PlacementConfig()
        self.refine = refine
        """The attitude refinement's travel settings (None: the lines keep the sensor's attitude)."""
        self.reference: list[LineResult] = []
        self.stage: TravelStage | None = None
        self.refiner: AttitudeRefiner | None = None
        self.placer: LinePlacer | None = None
        self.no_reference = 0
        self._earlier: list[TravelRecord] = []
        self._refined_earlier = {"refined": 0, "kept_sensor_attitude": 0}
        self._ready: list[tuple[str, LineResult]] = []
        self._builder: threading.Thread | None = None
        self._built: tuple[TravelStage, AttitudeRefiner | None] | BaseException | None = None

    def ready(self, wait: bool = False) -> bool:
        """True when a moving line can be matched now (the map is built, or there is no reference to build
        it from); else its build is started in a thread, or still running. ``wait``: until it is done."""
        if self.stage is not None or not self.reference:
            return True
        if self._builder is None:
            self._builder = threading.Thread(target=self._build, args=(list(self.reference),),
                                             name="reference-map", daemon=True)
            self._builder.start()
        self._builder.join(None if wait else 0.0)
        if self._builder.is_alive():
            return False
        built, self._builder, self._built = self._built, None, None
        if isinstance(built, BaseException):
            raise built
        if built is not None:
            self.stage, self.refiner = built
        return True

    def _build(self, reference: list[LineResult]) -> None:
        """The travel stage (and the refinement) on the reference lines, off the app's loop."""
        try:
            stage = TravelStage(reference, self.config)
            self._built = (stage, None if self.refine is None else self._refiner(stage, self.refine))
        except BaseException as exc:  # handed to the loop by ``ready``
            self._built = exc

    def new_reference(self) -> None:
        """Forget the reference map: the next reference lines build a new one (records so far are kept)."""
        self.ready(wait=True)
        self._earlier = self.records
        self._refined_earlier = self._refined_counts()
        self._drain_placer()
        self.stage = None
        self.refiner = None
        self.placer = None
        self.reference = []

    def step(self, phase: str, result: LineResult) -> tuple[TravelRecord | None, Ready]:
        """One processed line: its record (None without one) and the (phase, line) pairs ready for the map."""
        rec, line = self._match(phase, result)
        return rec, self.lines(phase, line, rec)

    def lines(self, phase: str, result: LineResult, rec: TravelRecord | None) -> list[tuple[str, LineResult]]:
        """The (phase, line) pairs ready for the map, in time order, after one line and its record.

        A moving line with a record waits in the placer for the later lines of its window; any other line
        goes out at once, after the moving lines that were still waiting.
        """
        if rec is None or self.stage is None:
            self._drain_placer()
            out = [*self._ready, (phase, result)]
        else:
            if self.placer is None:
                self.placer = LinePlacer(self.stage.origin, self.placement)
            out = [*self._ready, *((phase, line) for line in self.placer.add(result, rec))]
        self._ready = []
        return out

    def flush(self) -> list[tuple[str, LineResult]]:
        """Place the moving lines still waiting (the end of the run): the lines not yet taken."""
        self._drain_placer()
        out, self._ready = self._ready, []
        return out

    def _drain_placer(self) -> None:
        """The placer's waiting lines, placed, join the lines ready to go out."""
        if self.placer is not None:
            self._ready.extend(("moving", line) for line in self.placer.flush())

    def add(self, phase: str, result: LineResult) -> TravelRecord | None:
        """One processed line of a phase; the moving line's record (None without a reference map)."""
        return self._match(phase, result)[0]

    def _match(self, phase: str, result: LineResult) -> tuple[TravelRecord | None, LineResult]:
        """The line's record (None without a reference map) and the line, refined when the stage refines."""
        if phase == "reference":
            self.reference.append(result)
            return None, result
        if self.stage is None:
            if not self.reference:
                self.no_reference += 1
                return None, result
            self.ready(wait=True)
        assert self.stage is not None
        if result.after_gap:  # lines were dropped for a gap in their data: nothing differenced across it
            self.stage.restart_slip()
        if self.refiner is None:
            return self.stage.update(result), result
        refined = self.refiner.refine(result)
        return self.stage.update(refined), refined

    def _refiner(self, stage: TravelStage, refine: TravelConfig) -> AttitudeRefiner:
        """The refinement on the travel stage's reference map (its own when the map settings differ)."""
        same_map = (refine.average_standing, refine.refmap) == (stage.config.average_standing,
                                                                 stage.config.refmap)
        return AttitudeRefiner(self.reference, refine, (stage.refmap, stage.origin) if same_map else None)

    def _refined_counts(self) -> dict[str, int]:
        """Moving lines refined and kept with the sensor's attitude, over every reference map so far."""
        now = {} if self.refiner is None else self.refiner.summary()
        return {k: v + now.get(k, 0) for k, v in self._refined_earlier.items()}

    def refinement_summary(self) -> dict[str, int | str] | None:
        """The attitude refinement's counts for summary.json (None when the lines are not refined)."""
        if self.refine is None:
            return None
        return {**self._refined_counts(), "no_reference_map": self.no_reference,
                "no_reference_map_reason": ""}

    @property
    def records(self) -> list[TravelRecord]:
        """The moving lines' records so far."""
        return self._earlier + ([] if self.stage is None else self.stage.records)

    def alarms(self) -> list[Alarm]:
        """Every alarm change so far, in time order."""
        return [a for r in self.records for a in r.alarms]

    def summary(self) -> dict[str, Any]:
        """Counts and the alarms (level name, time, value, threshold) for summary.json."""
        recs = self.records
        return {"lines": len(recs), "travel_valid": sum(r.travel.valid for r in recs),
                "slip_valid": sum(r.slip.valid for r in recs), "no_reference": self.no_reference,
                "rejected": sum(r.slip.rejected for r in recs),
                "alarms": [{"t_s": a.t_s, "level": a.level.name.lower(), "value": a.value,
                            "threshold": a.threshold, "sigma": a.sigma} for a in self.alarms()]}

    def write(self, out_dir: Path) -> Path:
        """Write travel_moving.npz."""
        return savez_atomic(Path(out_dir) / TRAVEL_FILE, **record_arrays(self.records))


def record_arrays(records: list[TravelRecord]) -> dict[str, np.ndarray]:
    """Per-line columns and per-alarm columns (alarm_row: the record index that raised it)."""
    tr = [r.travel for r in records]
    sl = [r.slip for r in records]
    alarms = [(i, a) for i, r in enumerate(records) for a in r.alarms]
    f = np.array
    return {
        "index": f([r.index for r in records], np.int64), "t_s": f([r.t_s for r in records], float),
        "y_m": f([e.y_m for e in tr], float), "d_m": f([e.d_m for e in tr], float),
        "sigma_m": f([e.sigma_m for e in tr], float), "z_m": f([e.z_m for e in tr], float),
        "travel_valid": f([e.valid for e in tr], bool), "travel_reason": f([e.reason for e in tr], str),
        "d_cmd_m": f([r.d_cmd_m for r in records], float),
        "v_cmd_mps": f([r.v_cmd_mps for r in records], float),
        "slip": f([s.slip for s in sl], float), "slip_sigma": f([s.sigma for s in sl], float),
        "slip_filter_sigma": f([s.filter_sigma for s in sl], float),
        "slip_v_mps": f([s.v_mps for s in sl], float), "slip_travel_m": f([s.travel_m for s in sl], float),
        "slip_valid": f([s.valid for s in sl], bool), "slip_reason": f([s.reason for s in sl], str),
        "slip_raw": f([s.slip_raw for s in sl], float), "slip_rejected": f([s.rejected for s in sl], bool),
        "alarm_slip": f([r.alarm_slip for r in records], float),
        "alarm_slip_sigma": f([r.alarm_sigma for r in records], float),
        "alarm_row": f([i for i, _ in alarms], np.int64), "alarm_t_s": f([a.t_s for _, a in alarms], float),
        "alarm_level": f([int(a.level) for _, a in alarms], np.int64),
        "alarm_value": f([a.value for _, a in alarms], float),
        "alarm_threshold": f([a.threshold for _, a in alarms], float),
        "alarm_sigma": f([a.sigma for _, a in alarms], float),
    }


def load_records(out_dir: str | Path, t_map: Callable[[float], float] | None = None) -> list[TravelRecord]:
    """Read travel_moving.npz back as TravelRecords; ``t_map`` (optional) re-stamps each time."""
    with np.load(Path(out_dir) / TRAVEL_FILE) as data:
        c = {k: data[k] for k in data.files}
    stamp = t_map or (lambda t: t)
    by_row: dict[int, list[Alarm]] = {}
    for j, row in enumerate(c["alarm_row"]):
        by_row.setdefault(int(row), []).append(Alarm(
            stamp(float(c["alarm_t_s"][j])), Level(int(c["alarm_level"][j])), float(c["alarm_value"][j]),
            float(c["alarm_threshold"][j]), float(c["alarm_sigma"][j])))
    own = c.get("slip_filter_sigma", c["slip_sigma"])  # recorded before the filter's own sigma was kept
    nan = np.full(len(c["t_s"]), np.nan)
    judged, judged_sigma = c.get("alarm_slip", nan), c.get("alarm_slip_sigma", nan)  # before the alarms' own
    out = []
    for i, t in enumerate(c["t_s"]):
        t_s = stamp(float(t))
        est = TravelEstimate(t_s, float(c["y_m"][i]), float(c["d_m"][i]), float(c["sigma_m"][i]),
                             bool(c["travel_valid"][i]), str(c["travel_reason"][i]), float(c["z_m"][i]))
        slip = SlipEstimate(t_s, float(c["slip"][i]), float(c["slip_sigma"][i]), float(c["slip_v_mps"][i]),
                            float(c["slip_travel_m"][i]), bool(c["slip_valid"][i]), str(c["slip_reason"][i]),
                            float(c["slip_raw"][i]), bool(c["slip_rejected"][i]), filter_sigma=float(own[i]))
        out.append(TravelRecord(int(c["index"][i]), t_s, est, float(c["d_cmd_m"][i]),
                                float(c["v_cmd_mps"][i]), slip, tuple(by_row.get(i, ())),
                                alarm_slip=float(judged[i]), alarm_sigma=float(judged_sigma[i])))
    return out

