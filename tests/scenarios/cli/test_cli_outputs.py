"""rover-bench checks its output paths before any work: an unwritable --out, --junit or --json is a
bad-input error (exit 2) naming the option and the path, and nothing runs."""

from __future__ import annotations

import pytest

from scenarios import registry
from scenarios.cli.main import EXIT_INPUT, main


@pytest.fixture
def blocker(tmp_path):
    """A plain file: nothing can be created below it."""
    path = tmp_path / "file"
    path.write_text("x", encoding="utf-8")
    return path


@pytest.mark.parametrize("option", ["--out", "--junit"])
def test_run_refuses_an_unwritable_output_before_running(tmp_path, blocker, option, capsys, monkeypatch):
    paths = {"--out": str(tmp_path / "out"), "--junit": str(tmp_path / "junit.xml")}
    paths[option] = str(blocker / "below" / ("junit.xml" if option == "--junit" else ""))
    ran = []
    monkeypatch.setitem(registry.RUNNERS, "hil", lambda scenario, out_dir, *, speed=1.0: ran.append(1))
    code = main(["run", "ramp_pitch", "--out", paths["--out"], "--junit", paths["--junit"]])
    assert code == EXIT_INPUT
    assert ran == [], "refused before any simulation"
    err = capsys.readouterr().err
    assert option in err and str(blocker) in err
    assert not (tmp_path / "out").exists(), "nothing is created for a refused run"


def test_run_refuses_an_out_that_is_a_file(blocker, capsys):
    assert main(["run", "flat_standing", "--out", str(blocker)]) == EXIT_INPUT
    assert "is not a folder" in capsys.readouterr().err


def test_reproduce_refuses_a_json_path_that_is_a_folder(tmp_path, capsys):
    assert main(["reproduce", "table3", "--json", str(tmp_path)]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "--json" in err and "is a folder" in err
