"""The fault catalogue covers every fault kind: each kind of firmware_sim.fault_plan.FAULT_KINDS is the fault
of a scenario of scenarios/library/faults/, and each scenario states its behaviour and judges that every
line is accounted for and (but for those another part of the project owns) that its fault acted."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from firmware_sim.fault_plan import FAULT_KINDS

CATALOGUE = Path(__file__).resolve().parents[3] / "scenarios" / "library" / "faults"
FILES = sorted(p for p in CATALOGUE.glob("*.toml") if p.stem != "fault_base")
OWNED_ELSEWHERE = frozenset({"amu_silent", "can_unplug"})
"""Files the onboard's owner keeps (their criteria are theirs)."""


def kinds_of(path: Path) -> set[str]:
    """target.kind of each fault of a scenario file."""
    return {f"{f['target']}.{f['kind']}" for f in tomllib.loads(path.read_text("utf-8")).get("faults", ())}


def test_every_fault_kind_has_a_scenario():
    covered = set().union(*(kinds_of(p) for p in FILES))
    every = {f"{target}.{kind}" for target, kinds in FAULT_KINDS.items() for kind in kinds}
    assert every - covered == set()


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_each_scenario_states_its_behaviour_and_judges_its_lines(path):
    text = path.read_text("utf-8")
    assert "# Stated behaviour:" in text
    metrics = {c["metric"] for c in tomllib.loads(text)["criteria"]}
    assert {"lines_accounted", "onboard_exit_code"} <= metrics
    if path.stem not in OWNED_ELSEWHERE:
        assert "bench_fault_effects" in metrics
