"""One JUnit XML file for a suite: a testsuite per run, a testcase ``<run>.<metric>`` per criterion.

A failed criterion is a failure "measured X, limit op Y"; a run that could not run is an error testcase
``<run>.run`` carrying its error and traceback (its criteria, not judged, are skipped). Each testcase's
system-out lists the run's outputs as ``[[ATTACHMENT|path]]`` lines (the convention of Jenkins' and
GitLab's JUnit readers).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from scenarios.format.criteria import CriterionResult
from scenarios.judging.results import xml_safe
from scenarios.suite.execute import LOG_FILE, Outcome


def limit_text(criterion: CriterionResult) -> str:
    """``op value`` of a criterion, e.g. ``<= 5`` or ``within [9, 10.2]``."""
    threshold = criterion.threshold
    if isinstance(threshold, list | tuple):
        return f"{criterion.op} [{threshold[0]:g}, {threshold[1]:g}]"
    shown = f"{threshold:g}" if isinstance(threshold, int | float) else str(threshold)
    return f"{criterion.op} {shown}"


def measured_text(criterion: CriterionResult) -> str:
    """The measured value (6 significant digits), or ``no value`` (the criterion's note says why)."""
    if criterion.value is None or criterion.value != criterion.value:
        return "no value"
    return f"{criterion.value:.6g}"


def failure_message(criterion: CriterionResult) -> str:
    """``measured X, limit op Y`` (X says why there is no value when there is none)."""
    return f"measured {measured_text(criterion)}, limit {limit_text(criterion)}"


def attachments(outcome: Outcome) -> list[Path]:
    """The run's files: result.json, its log, the outputs it named that exist."""
    folder = outcome.folder
    paths = [folder / "result.json", folder / LOG_FILE, folder / "recording.mcap"]
    if outcome.result is not None:
        for item in outcome.result.outputs.values():
            if isinstance(item, str) and Path(item).is_file():
                paths.append(Path(item))
    seen: list[Path] = []
    for path in paths:
        if path.is_file() and path.resolve() not in [p.resolve() for p in seen]:
            seen.append(path)
    return seen


def _system_out(parent: ET.Element, outcome: Outcome) -> None:
    lines = [f"[[ATTACHMENT|{path.resolve()}]]" for path in attachments(outcome)]
    ET.SubElement(parent, "system-out").text = "\n".join(lines)


def _names(outcome: Outcome) -> list[str]:
    """``<run>.<metric>`` per criterion; a metric judged twice gets ``#2``, ``#3``."""
    out, seen = [], dict[str, int]()
    for criterion in outcome.result.criteria if outcome.result else ():
        seen[criterion.metric] = seen.get(criterion.metric, 0) + 1
        count = seen[criterion.metric]
        out.append(f"{outcome.run.name}.{criterion.metric}" + (f"#{count}" if count > 1 else ""))
    return out


def _testsuite(outcome: Outcome, suite_name: str) -> ET.Element:
    criteria = outcome.result.criteria if outcome.result else ()
    errors = 1 if outcome.verdict == "error" else 0
    known = outcome.extra.get("known_failure")
    xfail = outcome.verdict == "xfail"
    failures = 0 if errors or xfail else sum(not c.passed for c in criteria)
    failures += outcome.verdict == "xpass"
    skipped = len(criteria) if errors else (sum(not c.passed for c in criteria) if xfail else 0)
    element = ET.Element("testsuite", {
        "name": outcome.run.name, "tests": str(len(criteria) + errors), "failures": str(failures),
        "errors": str(errors), "skipped": str(skipped),
        "time": f"{outcome.wall_s:.3f}"})
    props = ET.SubElement(element, "properties")
    scenario = outcome.run.scenario
    for name, value in (("scenario", scenario.name), ("seed", scenario.seed), ("mode", scenario.mode),
                        ("folder", outcome.folder)):
        ET.SubElement(props, "property", {"name": name, "value": xml_safe(str(value))})
    classname = f"{suite_name}.{outcome.run.name}"
    if outcome.verdict == "notrun":  # a stopped suite never started it: one skipped testcase
        element.set("tests", "1")
        element.set("skipped", "1")
        case = ET.SubElement(element, "testcase", {"classname": classname, "name": f"{outcome.run.name}.run",
                                                   "time": "0"})
        ET.SubElement(case, "skipped", {"message": xml_safe(outcome.error or "not run")})
    if errors:
        case = ET.SubElement(element, "testcase", {"classname": classname, "name": f"{outcome.run.name}.run",
                                                   "time": f"{outcome.wall_s:.3f}"})
        message = outcome.error or "the run could not run"
        error = ET.SubElement(case, "error", {"message": xml_safe(message), "type": "RunError"})
        error.text = xml_safe(f"{message}\n\n{outcome.traceback}".strip())
        _system_out(case, outcome)
    if outcome.verdict == "xpass":
        case = ET.SubElement(element, "testcase", {"classname": classname,
                                                   "name": f"{outcome.run.name}.known_failure", "time": "0"})
        ET.SubElement(case, "failure", {"message": xml_safe(f"listed as a known failure ({known}) but it "
                                                            "passed: remove it from known_failures"),
                                        "type": "KnownFailurePassed"})
    for name, criterion in zip(_names(outcome), criteria, strict=True):
        case = ET.SubElement(element, "testcase", {"classname": classname, "name": xml_safe(name),
                                                   "time": "0"})
        if errors:
            ET.SubElement(case, "skipped", {"message": "not judged: the run could not run (see "
                                                       f"{outcome.run.name}.run)"})
        elif not criterion.passed and xfail:
            ET.SubElement(case, "skipped", {"message": xml_safe(f"known failure ({known}): "
                                                                f"{failure_message(criterion)}")})
        elif not criterion.passed:
            failure = ET.SubElement(case, "failure", {"message": xml_safe(failure_message(criterion)),
                                                      "type": "CriterionFailed"})
            failure.text = xml_safe(criterion.message)
        _system_out(case, outcome)
    return element


def suite_junit(outcomes: Sequence[Outcome], suite_name: str, wall_s: float) -> str:
    """The suite's JUnit XML text."""
    suites = [_testsuite(o, suite_name) for o in outcomes]
    total = {key: sum(int(s.get(key, "0")) for s in suites) for key in ("tests", "failures", "errors")}
    root = ET.Element("testsuites", {"name": suite_name, **{k: str(v) for k, v in total.items()},
                                     "time": f"{wall_s:.3f}"})
    root.extend(suites)
    ET.indent(root)
    return ET.tostring(root, encoding="unicode", xml_declaration=True) + "\n"
