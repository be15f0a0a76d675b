"""`rover-bench check` is exactly the validation `run` does: a bad file gets the same message, exit 2, no run.

Each case is a file found bad before (the issue's list); both commands run as the console script.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from tests.processes import script

SCRIPT = Path(script("rover-bench"))
HEAD = '[scenario]\nname = "bad"\nduration_s = 2\nmode = "direct"\n'

BAD = {
    "unknown_terrain_param": ('[terrain]\nkind = "undulating"\n[terrain.params]\nrock_count = 4\n',
                              "terrain.params.rock_count: unknown key; valid keys: resolution_m, extent_m, "
                              "max_slope_deg, n_rocks"),
    "terrain_param_out_of_range": ('[terrain]\nkind = "sandbox"\n[terrain.params]\nmound_m = 0.5\n',
                                   "terrain.params.mound_m: 0.5 is out of range; allowed 0 <= value <= 0.3"),
    "unknown_metric": ('[[criteria]]\nmetric = "lines_lots"\nop = "=="\nvalue = 0\n',
                       "criteria[0].metric: 'lines_lots' is not a valid choice; allowed: 'reference_lines'"),
    "unknown_estimator_key": ("[estimator]\naverage_atitude = true\n",
                              "estimator.average_atitude: unknown key; valid keys: average_attitude"),
    "string_for_boolean": ('[estimator]\naverage_standing = "false"\n',
                           "estimator.average_standing: expected a boolean (true or false), "
                           "got string 'false'"),
}


def rover_bench(*args: str) -> subprocess.CompletedProcess:
    """The console script, as a user runs it."""
    if not SCRIPT.exists():
        pytest.fail(f"console script missing: {SCRIPT} (make install)")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[3]))
    return subprocess.run([str(SCRIPT), *args], capture_output=True, text=True, timeout=120, env=env)


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory) -> dict[str, Path]:
    """One bad scenario file per case."""
    folder = tmp_path_factory.mktemp("bad")
    files = {}
    for name, (body, _) in BAD.items():
        files[name] = folder / f"{name}.toml"
        files[name].write_text(HEAD + body, encoding="utf-8")
    return files


def test_check_refuses_every_bad_file_naming_file_key_value_and_what_is_allowed(bad_files):
    done = rover_bench("check", *map(str, bad_files.values()))
    assert done.returncode == 2 and done.stdout == ""
    for name, (_, expect) in BAD.items():
        assert f"{bad_files[name]}: {expect}" in done.stderr, name
    assert done.stderr.count("1 problem; nothing was run") == len(BAD)


@pytest.mark.parametrize("name", list(BAD))
def test_run_refuses_the_same_file_with_the_same_message_and_runs_nothing(bad_files, tmp_path, name):
    checked = rover_bench("check", str(bad_files[name]))
    out = tmp_path / "out"
    ran = rover_bench("run", str(bad_files[name]), "--out", str(out), "--junit", str(tmp_path / "j.xml"))
    assert (checked.returncode, ran.returncode) == (2, 2)
    assert ran.stderr == checked.stderr and BAD[name][1] in ran.stderr
    assert ran.stdout == "" and not out.exists() and not (tmp_path / "j.xml").exists()


def test_check_accepts_every_library_scenario():
    from scenarios.registry import scenario_names

    done = rover_bench("check", *scenario_names())
    assert done.returncode == 0, done.stderr
    assert [line.split()[1] for line in done.stdout.splitlines()] == scenario_names()
