"""One validation for every configuration: each config dataclass of the project uses estimator.validation.

Found by walking the packages: a frozen dataclass whose name ends in ``Config``, or that declares a
field through estimator.validation, must be ``Validated`` and may not check its own fields in a
``__post_init__`` of its own; a bad value gives one message shape: ``source: key: value, what is allowed``.
"""

from __future__ import annotations

import ast
import dataclasses
import importlib
import inspect
import pkgutil
import re
import textwrap
from pathlib import Path

import pytest

from bench.world import Disturbance, WorldConfig
from estimator.errors import ConfigError
from estimator.geometry.compensation import LrfGeometry
from estimator.geometry.region import Region
from estimator.mapping.odometry import OdometryConfig
from estimator.mapping.pipeline import PipelineConfig
from estimator.slip.reference.refmap import RefMapConfig
from estimator.slip.travel import TravelConfig
from estimator.validation import Validated, check_table, field_specs, format_problems
from firmware_sim.devices import DeviceSetConfig
from gse.models.trend import TrendConfig
from scenarios.campaigns.spec import CampaignFileError, CampaignTable, load_campaign

PACKAGES = ("estimator", "bench", "firmware_sim", "scenarios", "gse")
SKIPPED = ("gse.ui",)
"""Qt widgets: no config dataclasses, and importing them needs a display."""


def _modules():
    for name in PACKAGES:
        package = importlib.import_module(name)
        yield package
        for info in pkgutil.walk_packages(package.__path__, f"{name}."):
            if info.name.startswith(SKIPPED) or info.name.endswith("__main__"):
                continue
            yield importlib.import_module(info.name)


def _config_classes() -> list[type]:
    found = []
    for module in _modules():
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ != module.__name__ or not dataclasses.is_dataclass(cls):
                continue
            frozen = cls.__dataclass_params__.frozen
            declared = bool(field_specs(cls)) or issubclass(cls, Validated)
            if frozen and (cls.__name__.endswith("Config") or declared):
                found.append(cls)
    return found


CONFIGS = _config_classes()


def _own_checks(cls: type) -> list[str]:
    """What is wrong with the class's own __post_init__: raises of its own, or the mechanism skipped."""
    if "__post_init__" not in cls.__dict__:
        return []
    tree = ast.parse(textwrap.dedent(inspect.getsource(cls.__dict__["__post_init__"])))
    out = [f"raises at line {node.lineno}" for node in ast.walk(tree) if isinstance(node, ast.Raise)]
    calls_super = any(isinstance(node, ast.Attribute) and node.attr == "__post_init__"
                      and isinstance(node.value, ast.Call) and getattr(node.value.func, "id", "") == "super"
                      for node in ast.walk(tree))
    if not calls_super:
        out.append("does not call super().__post_init__() (the fields go unchecked)")
    return out


def test_the_walk_finds_the_config_classes():
    names = {cls.__name__ for cls in CONFIGS}
    assert {"OnboardConfig", "PipelineConfig", "WorldConfig", "DeviceSetConfig", "TrendConfig",
            "CampaignTable", "Region", "LrfGeometry", "Disturbance"} <= names
    assert len(CONFIGS) >= 40


@pytest.mark.parametrize("cls", CONFIGS, ids=lambda c: f"{c.__module__}.{c.__name__}")
def test_every_config_class_is_validated_by_the_one_mechanism(cls):
    assert issubclass(cls, Validated), f"{cls.__name__} checks its fields outside estimator.validation"
    assert field_specs(cls), f"{cls.__name__} declares no field through estimator.validation"
    assert not _own_checks(cls), f"{cls.__name__}.__post_init__: {_own_checks(cls)}"


SHAPE = re.compile(r"^  (?P<source>\w+): (?P<key>[\w.\[\]]+): (?P<message>.+)$")


@pytest.mark.parametrize("cls", [c for c in CONFIGS if issubclass(c, Validated)],
                         ids=lambda c: f"{c.__module__}.{c.__name__}")
def test_every_refused_field_names_class_key_value_and_what_is_allowed(cls):
    wrong = object()
    with pytest.raises(ConfigError) as err:
        cls(**{name: wrong for name in field_specs(cls)})
    header, *lines = str(err.value).splitlines()
    assert header.startswith(f"{cls.__name__}: {len(field_specs(cls))} problem")
    keys = []
    for line in lines:
        match = SHAPE.match(line)
        assert match and match["source"] == cls.__name__, line
        assert re.search(r"\ballowed\b|\bexpected\b", match["message"]), line
        keys.append(match["key"].split(".")[0])
    assert keys == list(field_specs(cls))


BAD = [
    (PipelineConfig, "buffer_samples", 1, "1 is out of range; allowed 2 <= value"),
    (TravelConfig, "eq4_lines", -1, "-1 is out of range; allowed 0 <= value"),
    (RefMapConfig, "smooth_points", 4, "4 is not allowed; allowed: an odd integer >= 1"),
    (OdometryConfig, "mode", "gps", "'gps' is not a valid choice; allowed: 'body_forward', 'horizontal'"),
    (LrfGeometry, "front_step", 900, "900 is out of range; allowed 0 <= value <= 760 (steps - 1)"),
    (Region, "x_min", 2.0, "0.8 is not allowed; allowed: above x_min (2.0)"),
    (WorldConfig, "physics_hz", 10.0, "10.0 is out of range; allowed 60 <= value <= 2000"),
    (Disturbance, "amplitude_n", 2000.0, "2000.0 is out of range; allowed 0 <= value <= 1000"),
    (DeviceSetConfig, "host", "10.0.0.1", "'10.0.0.1' is not a valid choice; allowed: '127.0.0.1'"),
    (TrendConfig, "k_sigma", 0.0, "0.0 is out of range; allowed 0 < value"),
]


@pytest.mark.parametrize(("cls", "key", "value", "message"), BAD, ids=[c.__name__ for c, *_ in BAD])
def test_a_bad_value_gives_the_one_message_shape(cls, key, value, message):
    with pytest.raises(ConfigError) as err:
        cls(**{key: value})
    text = str(err.value)
    assert text.startswith(f"{cls.__name__}: 1 problem; nothing was run\n")
    where = "x_max" if cls is Region else key  # the relation names the bound that is out of order
    assert f"  {cls.__name__}: {where}: {message}" in text


def test_the_campaign_table_gives_the_one_message_shape_in_code_and_in_a_file(tmp_path):
    with pytest.raises(ConfigError, match=r"CampaignTable: samples: 0 is out of range; allowed 1 <= value"):
        CampaignTable(name="t", scenario="slip_ramp", samples=0)
    _, problems = check_table(CampaignTable, {"name": "t", "scenario": "slip_ramp", "measure": "all"},
                              "campaign")
    assert format_problems("c.toml", problems).endswith(
        "  c.toml: campaign.measure: 'all' is not a valid choice; allowed: 'scenario', 'line_travel'")
    path = Path(tmp_path, "c.toml")
    path.write_text('[campaign]\nname = "t"\nscenario = "slip_ramp"\nrequire_pass_rate = 1.5\n',
                    encoding="utf-8")
    with pytest.raises(CampaignFileError) as err:
        load_campaign(path)
    expected = f"  {path}: campaign.require_pass_rate: 1.5 is out of range; allowed 0 <= value <= 1"
    assert expected in str(err.value)
