"""The fault plan: every kind validated against the catalogue, placed from its origin, drawn by seed."""

from __future__ import annotations

import math

import pytest

from estimator.errors import ConfigError
from firmware_sim.fault_plan import FAULT_KINDS, FaultEvent, FaultPlan, parse_faults


def _minimal(target: str, kind: str) -> dict:
    """The smallest valid table of a kind: its needed fields with plausible values."""
    values = {"duration_s": 1.0, "rate": 0.5, "bias_mm": 20.0, "bias_deg": 1.0, "spike_deg": 5.0,
              "delay_s": 0.1, "slip": 0.5, "wheel": "front_left", "span_m": [1.0, 2.0]}
    spec = FAULT_KINDS[target][kind]
    return {"target": target, "kind": kind, **{name: values[name] for name in spec.needs}}


@pytest.mark.parametrize("target,kind", [(t, k) for t, kinds in FAULT_KINDS.items() for k in kinds])
def test_every_kind_takes_its_needed_fields_and_refuses_a_missing_one(target, kind):
    table = _minimal(target, kind)
    faults, problems = parse_faults([table])
    assert problems == [] and faults[0].name == f"{target}.{kind}"
    for name in FAULT_KINDS[target][kind].needs:
        _, problems = parse_faults([{k: v for k, v in table.items() if k != name}])
        assert problems == [("faults[0]." + name, f"missing: {target}.{kind} needs {name}")]


def test_a_field_the_kind_does_not_take_is_refused_naming_what_it_takes():
    with pytest.raises(ConfigError, match=r"lrf.reboot takes no rate \(it takes: nothing more\)"):
        FaultEvent(target="lrf", kind="reboot", rate=0.1)
    table = {"target": "amu", "kind": "bias", "duration_s": 1, "bias_deg": 1, "bias_mm": 3}
    _, problems = parse_faults([table])
    expected = "3.0: amu.bias takes no bias_mm (it takes: duration_s, bias_deg)"
    assert problems == [("faults[0].bias_mm", expected)]


def test_unknown_kind_and_target_name_what_is_allowed():
    _, problems = parse_faults([{"target": "lrf", "kind": "melt"}, {"target": "gps", "kind": "silent"}])
    assert problems[0][0] == "faults[0].kind" and "allowed: silent, reboot" in problems[0][1]
    assert problems[1][0] == "faults[1].target" and "'lrf'" in problems[1][1]
    assert parse_faults({"target": "lrf"})[1][0][0] == "faults"


def test_nothing_acts_before_the_origin_and_windows_count_from_it():
    plan = FaultPlan([FaultEvent(target="lrf", kind="silent", start_s=2.0, duration_s=1.5)])
    assert plan.active_at("lrf", "silent", 2.5) is None
    plan.arm(10.0)
    plan.arm(50.0)  # once only
    assert plan.active_at("lrf", "silent", 11.9) is None
    assert plan.active_at("lrf", "silent", 12.0) is not None
    assert plan.active_at("lrf", "silent", 13.5) is None
    plan.tick(14.0)
    assert [(e["edge"], e["t_s"]) for e in plan.log] == [("begin", 12.0), ("end", 13.5)]


def test_an_instant_fault_is_given_once_to_each_consumer():
    plan = FaultPlan([FaultEvent(target="lrf", kind="reboot", start_s=1.0)])
    plan.arm(0.0)
    assert plan.onsets("sensor", "lrf", "reboot", 0.5) == []
    assert len(plan.onsets("sensor", "lrf", "reboot", 1.0)) == 1
    assert plan.onsets("sensor", "lrf", "reboot", 9.0) == []
    assert len(plan.onsets("recorder", "lrf", "reboot", 9.0)) == 1
    assert plan.active_at("lrf", "reboot", 1.0) is None
    plan.tick(2.0)
    assert [e["edge"] for e in plan.log] == ["begin"]


def test_a_rate_without_duration_lasts_to_the_end_and_hits_near_its_rate():
    plan = FaultPlan([FaultEvent(target="lrf", kind="drop", rate=0.05)], seed=7)
    plan.arm(0.0)
    fault = plan.active_at("lrf", "drop", 1e6)
    assert fault is not None and math.isinf(fault.end_s)
    hits = sum(plan.hit(fault, 0.05 * i) for i in range(20000))
    assert 0.04 < hits / 20000 < 0.06


def test_draws_depend_on_seed_and_item_not_on_the_order_of_asking():
    def hits(seed: int, order: list[int]) -> dict[int, bool]:
        plan = FaultPlan([FaultEvent(target="can", kind="drop", rate=0.3)], seed=seed)
        plan.arm(0.0)
        fault = plan.faults[0]
        return {i: plan.hit(fault, i * 0.02) for i in order}

    forward = hits(3, list(range(200)))
    assert forward == hits(3, list(reversed(range(200))))
    assert forward != hits(4, list(range(200)))


def test_injected_fault_starts_from_now_and_reports_its_effects():
    plan = FaultPlan(seed=1)
    plan.arm(0.0)
    fault = plan.inject(FaultEvent(target="amu", kind="silent", start_s=0.5, duration_s=2.0), now_s=30.0)
    assert (fault.begin_s, fault.end_s) == (30.5, 32.5)
    plan.count(fault, "frames_dropped", 3)
    assert plan.report()[0]["effects"] == {"frames_dropped": 3}
    assert plan.report()[0]["begin_s"] == 30.5
