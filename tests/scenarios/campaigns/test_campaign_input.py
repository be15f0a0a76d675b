"""Campaign input as a researcher writes it: TOML's own dotted keys, a parameter set in two places, --only
and --scheduler values."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

from tests.processes import script

ROVER_BENCH = script("rover-bench")
LIBRARY = Path(__file__).resolve().parents[3] / "scenarios" / "library"
HEAD = '[campaign]\nname = "t"\nscenario = "slip_ramp"\nseeds = [1, 2]\n'


def dry_run(tmp_path: Path, name: str, text: str, head: str = HEAD) -> subprocess.CompletedProcess:
    path = tmp_path / f"{name}.toml"
    path.write_text(head + text, encoding="utf-8")
    return subprocess.run([ROVER_BENCH, "campaign", str(path), "--dry-run", "--out", str(tmp_path / name)],
                          capture_output=True, text=True, timeout=120)


QUOTED = ('samples = 2\n[set]\n"scenario.duration_s" = 3.0\n"lrf.preset" = "ideal"\n'
          '"terrain.params.n_rocks" = 2\n'
          '[grid]\n"rover.speed_m_s" = [0.01, 0.02]\n'
          '[grid.attitude]\nnone = {"attitude_error.mode" = "none"}\n'
          'pm2 = {"attitude_error.mode" = "uniform", "attitude_error.bound_deg" = 2.0}\n'
          '[random]\n"lrf.noise_mm" = {uniform = [1.0, 5.0]}\n'
          '"terrain.params.max_slope_deg" = {uniform = [1.0, 5.0]}\n')
DOTTED = ('samples = 2\n[set]\nscenario.duration_s = 3.0\nlrf.preset = "ideal"\nterrain.params.n_rocks = 2\n'
          '[grid]\nrover.speed_m_s = [0.01, 0.02]\n'
          '[grid.attitude]\nnone = {attitude_error.mode = "none"}\n'
          'pm2 = {attitude_error.mode = "uniform", attitude_error.bound_deg = 2.0}\n'
          '[random]\nlrf.noise_mm = {uniform = [1.0, 5.0]}\n'
          'terrain.params.max_slope_deg = {uniform = [1.0, 5.0]}\n')


def test_toml_dotted_keys_name_the_same_parameters_as_quoted_ones(tmp_path):
    """On a base whose terrain has parameters of its own: a dotted terrain.params key sets one of them."""
    base = (LIBRARY / "slip_ramp.toml").read_text(encoding="utf-8")
    params = 'params = {n_rocks = 4, rock_radius_m = [0.1, 0.2]}\n'
    assert "[terrain]" not in base, "slip_ramp takes its undulating terrain from slip_base"
    base += "\n[terrain]\n" + params                      # laid over slip_base's [terrain] kind
    (tmp_path / "base.toml").write_text(base, encoding="utf-8")
    head = HEAD.replace('"slip_ramp"', '"base.toml"')
    quoted, dotted = dry_run(tmp_path, "quoted", QUOTED, head), dry_run(tmp_path, "dotted", DOTTED, head)
    assert quoted.returncode == 0, quoted.stderr
    assert dotted.returncode == 0, dotted.stderr
    assert dotted.stdout == quoted.stdout  # the same runs, settings and keys
    assert "16 runs (16 distinct)" in quoted.stdout


@pytest.mark.parametrize(("text", "where", "other"), [
    ('[grid]\n"rover.speed_m_s" = [0.01, 0.02]\n[grid.fast]\na = {"rover.speed_m_s" = 0.03}\n'
     'b = {"lrf.noise_mm" = 2.0}\n', "grid.fast", "grid.rover.speed_m_s"),
    ('samples = 2\n[grid]\n"rover.speed_m_s" = [0.01, 0.02]\n'
     '[random]\n"rover.speed_m_s" = {uniform = [0.01, 0.02]}\n', "random.rover.speed_m_s",
     "grid.rover.speed_m_s"),
    ('[set]\n"rover.speed_m_s" = 0.01\n[grid]\n"rover.speed_m_s" = [0.01, 0.02]\n',
     "grid.rover.speed_m_s", "set.rover.speed_m_s"),
    ('[set]\n"terrain.params" = {n_rocks = 3}\n[grid]\n"terrain.params.n_rocks" = [1, 2]\n',
     "grid.terrain.params.n_rocks", "set.terrain.params"),
    ('[grid]\n"rover.speed_m_s" = [0.01]\nrover.speed_m_s = [0.02]\n', "grid.rover.speed_m_s", "grid"),
])
def test_a_parameter_set_in_two_places_is_refused_naming_both(tmp_path, text, where, other):
    proc = dry_run(tmp_path, "twice", text)
    assert proc.returncode == 2, proc.stdout
    assert where in proc.stderr and other in proc.stderr, proc.stderr
    assert "nothing was run" in proc.stderr and not (tmp_path / "twice").exists()


GRID = 'seeds = [1, 2, 3]\n[grid]\n"rover.speed_m_s" = [0.01, 0.02]\n'


def runs_listed(proc: subprocess.CompletedProcess) -> list[str]:
    """(seed, labels) of each run a dry run lists."""
    assert proc.returncode == 0, proc.stderr
    return [line.split("\t", 2)[2] for line in proc.stdout.splitlines() if "\t" in line]


def test_only_repeated_on_one_axis_takes_every_value(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(HEAD.replace("seeds = [1, 2]\n", "") + GRID, encoding="utf-8")
    cli = [ROVER_BENCH, "campaign", str(path), "--dry-run"]
    both = subprocess.run([*cli, "--only", "seed=1", "--only", "seed=3"], capture_output=True, text=True)
    assert sorted(runs_listed(both)) == sorted(f'seed={s}\t{{"rover.speed_m_s": {v}}}'
                                               for s in (1, 3) for v in (0.01, 0.02))
    one = subprocess.run([*cli, "--only", "seed=1,3", "--only", "rover.speed_m_s=0.020"],
                         capture_output=True, text=True)
    assert runs_listed(one) == ['seed=1\t{"rover.speed_m_s": 0.02}', 'seed=3\t{"rover.speed_m_s": 0.02}']


def test_only_with_a_value_no_run_has_lists_the_values_there_are(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(HEAD.replace("seeds = [1, 2]\n", "") + GRID, encoding="utf-8")
    proc = subprocess.run([ROVER_BENCH, "campaign", str(path), "--dry-run", "--only", "rover.speed_m_s=0.03"],
                          capture_output=True, text=True)
    assert proc.returncode == 2, proc.stdout
    assert "rover.speed_m_s" in proc.stderr and "0.03" in proc.stderr
    assert "0.01, 0.02" in proc.stderr, proc.stderr


@pytest.mark.parametrize("address", ["notaurl", "tcp://127.0.0.1", "tcp://127.0.0.1:port", "foo://127.0.0.1:1"])
def test_a_bad_scheduler_address_is_refused_with_what_is_allowed(tmp_path, address):
    path = tmp_path / "c.toml"
    path.write_text(HEAD, encoding="utf-8")
    cli = [ROVER_BENCH, "campaign", str(path), "--scheduler", address, "--out", str(tmp_path / "o")]
    proc = subprocess.run(cli, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and address in proc.stderr and "tcp://HOST:PORT" in proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_random_entry_refused_at_every_sample_is_reported_a_few_times(tmp_path):
    text = 'samples = 20\n[random]\n"terrain.params.n_rocks" = {uniform = [0, 10]}\n'
    proc = dry_run(tmp_path, "floats", text)
    assert proc.returncode == 2, proc.stdout
    lines = [ln for ln in proc.stderr.splitlines() if "random.terrain.params.n_rocks" in ln]
    assert len(lines) == 4, proc.stderr
    assert "expected an integer, got float" in lines[0] and "and 17 more run(s)" in lines[-1]


def test_a_line_travel_campaign_refuses_criteria_on_metrics_it_does_not_produce(tmp_path):
    """measure = "line_travel" produces the per-line metrics only: the base scenario's criteria (slip RMSE,
    alarm delays, ...) would fail every run for a missing metric."""
    proc = dry_run(tmp_path, "lt", 'measure = "line_travel"\n')
    assert proc.returncode == 2, proc.stdout
    assert "'slip_rmse'" in proc.stderr and "line_travel" in proc.stderr and "line_rmse_mm" in proc.stderr
    assert "[[criteria]]" in proc.stderr
    own = ('measure = "line_travel"\n[[criteria]]\nmetric = "line_rmse_mm"\nop = "<="\nvalue = 5.0\n'
           '[[criteria]]\nmetric = "moving_lines"\nop = ">"\nvalue = 0\n')
    assert dry_run(tmp_path, "lt_own", own).returncode == 0
