"""Value checkers of the scenario schema for structured fields (tables, arrays of pairs, vectors)."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

from scenarios.format.spec import BadValueError, check_number, is_number, show


def number_table(value: Any) -> Mapping[str, float | tuple[float, ...]]:
    """A free-form table of numbers (or arrays of numbers), e.g. ``[terrain.params]``."""
    if not isinstance(value, Mapping):
        raise BadValueError(f"expected a table of numbers, got {show(value)}")
    out: dict[str, float | tuple[float, ...]] = {}
    for key, item in value.items():
        try:
            if isinstance(item, list | tuple):
                out[key] = tuple(check_number(v) for v in item)
            else:
                out[key] = check_number(item)
        except BadValueError as exc:
            raise BadValueError(f"{exc} (the table holds numbers or arrays of numbers)", key) from None
    return MappingProxyType(out)


def slip_profile(value: Any) -> tuple[tuple[float, float], ...]:
    """Array of [t_s, s] pairs: t_s >= 0 strictly increasing, 0 <= s <= 1."""
    if not isinstance(value, list | tuple):
        raise BadValueError(f"expected an array of [t_s, s] pairs, got {show(value)}")
    pairs: list[tuple[float, float]] = []
    for i, item in enumerate(value):
        if not isinstance(item, list | tuple) or len(item) != 2:
            raise BadValueError(f"entry {i} {show(item)}: expected a pair [t_s, s]")
        try:
            t_s = check_number(item[0], 0.0)
            s = check_number(item[1], 0.0, 1.0)
        except BadValueError as exc:
            raise BadValueError(f"entry {i} {show(item)}: {exc} (t_s >= 0, 0 <= s <= 1)") from None
        if pairs and t_s <= pairs[-1][0]:
            raise BadValueError(f"entry {i} {show(item)}: t_s {t_s:g} does not follow {pairs[-1][0]:g}; "
                      "t_s must increase strictly")
        pairs.append((t_s, s))
    return tuple(pairs)


def stop_table(value: Any) -> tuple[tuple[float, float], ...]:
    """Array of [start_s, end_s] stands of the moving part: 0 <= start < end, each after the previous one."""
    if not isinstance(value, list | tuple):
        raise BadValueError(f"expected an array of [start_s, end_s] pairs, got {show(value)}")
    out: list[tuple[float, float]] = []
    for i, item in enumerate(value):
        if not isinstance(item, list | tuple) or len(item) != 2:
            raise BadValueError(f"entry {i} {show(item)}: expected a pair [start_s, end_s]")
        a, b = check_number(item[0], 0.0), check_number(item[1], 0.0)
        if b <= a or (out and a < out[-1][1]):
            raise BadValueError(f"entry {i} {show(item)}: stands need start < end, each after the previous "
                                "one (seconds from the start of the moving part)")
        out.append((a, b))
    return tuple(out)


def bias_vector(value: Any) -> tuple[float, float, float]:
    """[roll, pitch, yaw] in degrees, each within +-10."""
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise BadValueError(f"{show(value)}: expected an array [roll, pitch, yaw] of three numbers (deg)")
    roll, pitch, yaw = (check_number(v, -10.0, 10.0) for v in value)
    return (roll, pitch, yaw)


ODOMETRY = ("body_forward", "horizontal")
"""Choices of the estimator option ``odometry``."""
ESTIMATOR_DEFAULTS: Mapping[str, Any] = MappingProxyType({"average_attitude": False,
                                                         "odometry": "body_forward"})
"""Estimator options every scenario has (a file may add others, passed through as they are)."""
ESTIMATOR_OPTIONS: Mapping[str, str] = MappingProxyType({
    "average_attitude": "compensate each line with the mean attitude of its samples",
    "odometry": "wheel odometry model: " + " or ".join(ODOMETRY),
    "attitude_change_threshold_deg": "attitude spread inside a line above which it is flagged",
    "average_standing": "compensate the standing sweep with its mean attitude",
    "slip": "run the travel and slip stage and judge it",
    "matcher": "travel matcher by name (dense, M1, M2)",
    "eq4_lines": "lines of the paper's equation-4 slip",
    "refine_attitude": "compensate moving lines with the attitude the dense match fits",
    "attitude_sigma_deg": "the attitude sensor's 1-sigma, the refinement's prior",
})
"""The estimator options the runners read, with what each does (campaign parameters are checked on it)."""


def estimator_options(value: Any) -> Mapping[str, Any]:
    """Free-form estimator options over ESTIMATOR_DEFAULTS: booleans, numbers or strings; known keys typed."""
    if not isinstance(value, Mapping):
        raise BadValueError(f"expected a table, got {show(value)}")
    for key, item in value.items():
        if key == "average_attitude" and not isinstance(item, bool):
            raise BadValueError(f"{show(item)}: expected a boolean (true or false)", key)
        if key == "refine_attitude" and not isinstance(item, bool):
            raise BadValueError(f"{show(item)}: expected a boolean (true or false)", key)
        if key == "attitude_sigma_deg" and not (is_number(item) and 0 < item <= 10):
            raise BadValueError(f"{show(item)}: expected a number in (0, 10] (the sensor's 1-sigma, deg)",
                                key)
        if key == "odometry" and item not in ODOMETRY:
            raise BadValueError(f"{show(item)} is not a valid choice; allowed: "
                                + ", ".join(repr(c) for c in ODOMETRY), key)
        if not (isinstance(item, bool | str) or is_number(item)):
            raise BadValueError(f"{show(item)}: options are booleans, numbers or strings", key)
    return MappingProxyType({**ESTIMATOR_DEFAULTS, **value})
