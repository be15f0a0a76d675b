"""The rover-bench command with fake runners and reproductions (no bench needed)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from scenarios import registry
from scenarios.cli.main import main
from scenarios.registry import resolve, scenario_names

CALLS: list[dict] = []


def fake_runner(metrics: dict):
    """A runner returning fixed metrics, recording how it was called."""
    def run(scenario, out_dir: Path, *, speed: float = 1.0) -> dict:
        CALLS.append({"scenario": scenario, "out_dir": out_dir, "speed": speed})
        (out_dir / "report.html").write_text("<html></html>")
        return {"metrics": metrics, "outputs": {"report": out_dir / "report.html"}}
    return run


GOOD = {"compensated_mesh_error_mm": np.float64(18.0), "uncompensated_mesh_error_mm": 290.0,
        "compensated_over_uncompensated": 18 / 290, "lines_lost": np.int64(0),
        "pitch_min_deg": 9.6, "pitch_max_deg": 11.0}


@pytest.fixture(autouse=True)
def fake_registries(monkeypatch):
    """Both modes run the fake runner with good metrics unless a test says otherwise."""
    CALLS.clear()
    monkeypatch.setattr(registry, "RUNNERS", {"hil": fake_runner(GOOD), "direct": fake_runner(GOOD)})
    monkeypatch.setattr(registry, "REPRODUCTIONS", {"table3": lambda args: {"seeds": args.seeds,
                                                                             "rows": [1.5, float("nan")]}})


def read_json(path: Path) -> dict:
    return json.loads(path.read_text(), parse_constant=lambda token: pytest.fail(f"invalid JSON {token}"))


def test_run_passes_writes_result_and_junit(tmp_path, capsys):
    out, junit = tmp_path / "run", tmp_path / "ci" / "junit.xml"
    code = main(["run", "ramp_pitch", "--out", str(out), "--junit", str(junit), "--speed", "4"])
    assert code == 0
    data = read_json(out / "result.json")
    assert data["passed"] is True and data["scenario"] == "ramp_pitch" and data["mode"] == "hil"
    assert data["seed"] == 1 and len(data["criteria"]) == 6
    assert data["metrics"]["lines_lost"] == 0 and data["outputs"]["report"] == str(out / "report.html")
    suite = ET.parse(junit).getroot().find("testsuite")
    assert suite.get("name") == "ramp_pitch" and suite.get("failures") == "0"
    assert len(suite.findall("testcase")) == 6
    assert CALLS[0]["speed"] == 4.0 and CALLS[0]["out_dir"] == out
    printed = capsys.readouterr().out
    assert printed.startswith("PASS  ramp_pitch") and printed.count("  PASS  ") == 6
    assert str(out / "result.json") in printed and str(junit) in printed


def test_run_fails_with_exit_1_and_failure_in_junit(tmp_path, monkeypatch, capsys):
    bad = dict(GOOD, compensated_mesh_error_mm=31.25)
    monkeypatch.setitem(registry.RUNNERS, "hil", fake_runner(bad))
    junit = tmp_path / "j.xml"
    assert main(["run", "ramp_pitch", "--out", str(tmp_path / "o"), "--junit", str(junit)]) == 1
    data = read_json(tmp_path / "o" / "result.json")
    assert data["passed"] is False
    assert [c["passed"] for c in data["criteria"]].count(False) == 1
    failures = ET.parse(junit).getroot().findall("testsuite/testcase/failure")
    assert len(failures) == 1 and "31.25" in failures[0].get("message")
    assert "  FAIL  with attitude compensation" in capsys.readouterr().out


def test_seed_and_mode_overrides_reach_runner_and_result(tmp_path):
    assert main(["run", "ramp_pitch", "--out", str(tmp_path), "--seed", "123", "--mode", "direct"]) == 0
    data = read_json(tmp_path / "result.json")
    assert (data["seed"], data["mode"]) == (123, "direct")
    assert CALLS[0]["scenario"].seed == 123
    assert data["seeds"]["terrain"] == CALLS[0]["scenario"].seed_for("terrain")


def test_missing_metric_fails_the_run(tmp_path, monkeypatch):
    monkeypatch.setitem(registry.RUNNERS, "hil", fake_runner({"lines_lost": 0}))
    assert main(["run", "three_wheel_roll", "--out", str(tmp_path)]) == 1
    notes = [c["note"] for c in read_json(tmp_path / "result.json")["criteria"] if not c["passed"]]
    assert len(notes) == 2 and all("missing" in n for n in notes)


def test_unknown_name_exits_2_lists_known_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "never"
    assert main(["run", "ramp_pich", "--out", str(out), "--junit", str(tmp_path / "j.xml")]) == 2
    err = capsys.readouterr().err
    assert ", ".join(scenario_names()) in err and "ramp_pitch" in err
    assert not out.exists() and not (tmp_path / "j.xml").exists() and CALLS == []


def test_bad_file_exits_2_with_every_problem(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text('[scenario]\nname = "b"\nduration_s = 1\n[rover]\nspeed_m_s = 1\n[tilt]\nrate = 3\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert str(path) in err and "rover.speed_m_s" in err and "tilt.rate" in err
    assert not (tmp_path / "o").exists() and CALLS == []


@pytest.mark.parametrize("argv", [["run", "ramp_pitch"], ["run", "ramp_pitch", "--out", "x", "--speed", "0"],
                                  ["run", "ramp_pitch", "--out", "x", "--mode", "fast"], ["frobnicate"]])
def test_usage_errors_exit_2(argv, capsys):
    assert main(argv) == 2
    assert CALLS == []


def test_runner_that_raises_exits_3_and_still_writes_result(tmp_path, monkeypatch, capsys):
    def explode(scenario, out_dir, *, speed=1.0):
        raise RuntimeError("physics diverged")
    monkeypatch.setitem(registry.RUNNERS, "hil", explode)
    junit = tmp_path / "j.xml"
    assert main(["run", "ramp_pitch", "--out", str(tmp_path), "--junit", str(junit)]) == 3
    data = read_json(tmp_path / "result.json")
    assert data["passed"] is False and data["error"] == "RuntimeError: physics diverged"
    assert ET.parse(junit).getroot().find("testsuite/testcase/error") is not None
    assert "physics diverged" in capsys.readouterr().out


def test_runner_with_a_bad_return_value_exits_3(tmp_path, monkeypatch):
    monkeypatch.setitem(registry.RUNNERS, "hil", lambda scenario, out_dir, *, speed=1.0: [1, 2])
    assert main(["run", "ramp_pitch", "--out", str(tmp_path)]) == 3
    assert "runner must return" in read_json(tmp_path / "result.json")["error"]


def test_runner_module_that_cannot_be_imported_exits_3(tmp_path, monkeypatch):
    monkeypatch.setitem(registry.RUNNERS, "hil", "scenarios.no_such_runner:run")
    assert main(["run", "ramp_pitch", "--out", str(tmp_path)]) == 3
    assert "no_such_runner" in read_json(tmp_path / "result.json")["error"]


def test_list_prints_names_and_descriptions(capsys):
    assert main(["list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    names = [line.split()[0] for line in lines]
    assert names == scenario_names() and {"ramp_pitch", "three_wheel_roll"} <= set(names)
    assert "Experiment 1" in lines[names.index("ramp_pitch")]


def test_check_validates_without_running(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\nname = "b"\nduration_s = -1\n')
    assert main(["check", "ramp_pitch", "flat_standing"]) == 0
    assert main(["check", "ramp_pitch", str(bad)]) == 2
    assert "scenario.duration_s" in capsys.readouterr().err and CALLS == []


def test_reproduce_prints_and_writes_json(tmp_path, capsys):
    target = tmp_path / "t3.json"
    assert main(["reproduce", "table3", "--json", str(target), "--seeds", "3"]) == 0
    assert read_json(target) == {"seeds": 3, "rows": [1.5, None]}
    assert '"seeds": 3' in capsys.readouterr().out
    assert main(["reproduce", "table3", "--out", str(tmp_path / "o")]) == 0
    assert read_json(tmp_path / "o" / "table3.json")["seeds"] is None


def test_reproduce_unknown_name_lists_known(capsys):
    assert main(["reproduce", "fig99"]) == 2
    assert "known: table3" in capsys.readouterr().err


def test_registry_entries_are_imported_lazily_by_path(monkeypatch, tmp_path):
    import inspect

    import scenarios.runners.direct
    import scenarios.runners.hil
    from scenarios.format.schema import MODES

    assert resolve({"dumps": "json:dumps"}, "dumps", "thing") is json.dumps
    with pytest.raises(Exception, match="no 'nope'"):
        resolve({"x": "json:nope"}, "x", "thing")
    monkeypatch.undo()  # the real registry, not this module's fakes
    modules = {"direct": scenarios.runners.direct, "hil": scenarios.runners.hil}
    scenario = registry.get_runner  # any object stands in for a Scenario in the signature check
    for mode in MODES:  # every mode a scenario may name has a runner that takes the runner call
        runner = registry.get_runner(mode)
        assert runner.run is modules[mode].run
        inspect.signature(runner.run).bind(scenario, tmp_path, speed=2.0)
        # the options a runner declares are parameters of its function; the others it has are not the CLI's
        declared = {name: object() for name in runner.options}
        inspect.signature(runner.run).bind(scenario, tmp_path, speed=2.0, **declared)
        params = inspect.signature(runner.run).parameters
        assert all(p.default is not p.empty for name, p in params.items()
                   if name not in {"scn", "scenario", "out_dir", *runner.options}), mode
    assert registry.get_runner("direct").options == ("link", "telemetry_to")
    assert registry.get_runner("hil").options == ("link", "attitude")
    with pytest.raises(Exception, match="runner mode"):
        registry.get_runner("fast")


def test_console_script_is_installed():
    script = Path(sys.executable).parent / "rover-bench"
    if not script.exists():
        pytest.skip("rover-bench console script not installed (pip install -e .)")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[3]))
    done = subprocess.run([str(script), "list"], capture_output=True, text=True, timeout=60, env=env)
    assert done.returncode == 0 and "ramp_pitch" in done.stdout


def test_attitude_option_goes_only_to_a_runner_that_declares_it(tmp_path, capsys, monkeypatch):
    serial = ["--attitude", "serial"]
    assert main(["run", "ramp_pitch", "--mode", "direct", *serial, "--out", str(tmp_path / "d")]) == 2
    assert "applies to HIL runs only" in capsys.readouterr().err
    assert main(["run", "ramp_pitch", *serial, "--out", str(tmp_path / "h")]) == 2  # the hil fake: bare
    assert "takes no attitude option" in capsys.readouterr().err
    seen = []
    monkeypatch.setitem(registry.RUNNERS, "hil", registry.Runner(
        lambda scenario, out_dir, *, speed=1.0, attitude="can": seen.append(attitude) or {"metrics": GOOD},
        attitude=True))
    assert main(["run", "ramp_pitch", *serial, "--out", str(tmp_path / "s")]) == 0
    assert seen == ["serial"]
