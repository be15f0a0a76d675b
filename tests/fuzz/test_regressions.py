"""What the fuzzing found, each with its minimal input: TOML nested past the parser's recursion
(RecursionError from tomllib, or from repr in a message), dotted keys whose parse time grows with their
square (2,000 parts took 1.5 s; 30,000 would take minutes), a suite's scenario path with a NUL byte
(ValueError) and a scenario path too long for the file system (OSError). Each is now the file's own
ConfigError (exit 2 from the command line), and the bound (estimator.validation.loads_toml) lets every
file the project ships through."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from estimator.errors import ConfigError
from estimator.validation import MAX_TOML_DEPTH, loads_toml
from scenarios.campaigns.spec import load_campaign
from scenarios.format.loader import load_scenario, loads_scenario
from scenarios.suite.overrides import parse_value
from scenarios.suite.plan import plan_runs
from scenarios.suite.spec import load_suite

ROOT = Path(__file__).resolve().parents[2]
NESTED = "x = " + "[" * 600 + "]" * 600 + "\n"
DOTTED = ".".join(["a"] * 2000) + " = 1\n"


def write(tmp_path: Path, text: str, name: str = "f.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize("text", [NESTED, "x = " + "{a=" * 400 + "1" + "}" * 400 + "\n", DOTTED,
                                  f'[scenario]\n"{"a" * 3}".' + '"a".' * 40 + "b = 1\n"])
def test_a_scenario_nested_too_deep_or_with_a_long_dotted_key_is_a_config_error(tmp_path, text):
    with pytest.raises(ConfigError, match=r"nested more than 32 deep|dotted key of more than 32 parts"):
        load_scenario(write(tmp_path, text))
    with pytest.raises(ConfigError, match="TOML syntax error"):
        loads_scenario(text)


def test_a_campaign_and_a_suite_nested_too_deep_are_config_errors(tmp_path):
    deep_seeds = '[campaign]\nname = "c"\nscenario = "flat_standing"\nseeds = ' + "[" * 300 + "]" * 300
    with pytest.raises(ConfigError, match="nested more than 32 deep"):
        load_campaign(write(tmp_path, deep_seeds + "\n"))
    deep_set = '[suite]\nname = "s"\n[[runs]]\nscenario = "slip_ramp"\n[runs.set]\n' + DOTTED
    with pytest.raises(ConfigError, match="dotted key"):
        load_suite(str(write(tmp_path, deep_set, "s.toml")))


def test_a_campaign_of_more_runs_than_max_runs_is_refused_before_any_is_built(tmp_path):
    from scenarios.campaigns.spec import MAX_RUNS

    huge = ('[campaign]\nname = "c"\nscenario = "flat_standing"\nseeds = {first = 0, count = 100000}\n'
            'samples = 100000\n[random]\n"rover.speed_m_s" = {uniform = [0.01, 0.02]}\n')
    with pytest.raises(ConfigError, match=f"10000000000 runs .*allowed at most {MAX_RUNS}"):
        load_campaign(write(tmp_path, huge))


def test_a_suite_run_with_a_nul_or_an_overlong_path_is_not_found(tmp_path):
    nul = load_suite(str(write(tmp_path, '[suite]\nname = "s"\n[[runs]]\nscenario = "a/\\u0000.toml"\n')))
    with pytest.raises(ConfigError, match="not found"):
        plan_runs(nul.entries)
    with pytest.raises(ConfigError, match="not found"):
        load_scenario("a/" + "x" * 5000 + ".toml")


def test_loads_toml_keeps_every_shipped_file_and_its_bound_is_exact():
    files = [p for pattern in ("scenarios/**/*.toml", "estimator/**/*.toml", "examples/**/*.toml")
             for p in ROOT.glob(pattern)]
    assert len(files) > 20
    for path in files:
        assert loads_toml(path.read_text()) == tomllib.loads(path.read_text()), path
    inner = MAX_TOML_DEPTH  # arrays around the value, below the document
    assert loads_toml("x = " + "[" * inner + "]" * inner)["x"]
    with pytest.raises(tomllib.TOMLDecodeError):
        loads_toml("x = " + "[" * (inner + 1) + "]" * (inner + 1))
    assert loads_toml(".".join(["a"] * MAX_TOML_DEPTH) + " = 1")
    with pytest.raises(tomllib.TOMLDecodeError):
        loads_toml(".".join(["a"] * (MAX_TOML_DEPTH + 1)) + " = 1")
    assert loads_toml('x = "' + "a." * 100 + '"\ny = 1.5') == {"x": "a." * 100, "y": 1.5}  # no key


def test_a_set_value_nested_too_deep_is_taken_as_text():
    assert parse_value("[" * 600) == "[" * 600
    assert parse_value("[1, [2]]") == [1, [2]]


def test_rover_bench_refuses_a_nested_scenario_file_with_exit_2(tmp_path):
    path = write(tmp_path, NESTED)
    proc = subprocess.run([sys.executable, "-m", "scenarios.cli.main", "run", str(path), "--out",
                           str(tmp_path / "out")], capture_output=True, text=True, timeout=240)
    assert proc.returncode == 2, proc.stderr
    assert "nested more than 32 deep" in proc.stderr and "Traceback" not in proc.stderr
