"""``rover-bench campaign`` on a real Dask LocalCluster: same table on 1 and 2 workers, resumed after an
interrupt without repeating runs, and a worker killed mid-run losing no row and duplicating none; on an
existing cluster (a dask scheduler and worker as processes) with the progress bar on a terminal.

The campaigns are tiny: slip_ramp's world without the standing sweep, the LRF held at 85 deg, driving
1 s (about 1 s of CPU a run); the real bench, judged as a scenario run is.
"""

from __future__ import annotations

import fcntl
import json
import os
import pty
import signal
import struct
import subprocess
import termios
import threading
import time
from contextlib import ExitStack
from pathlib import Path

import pandas as pd
import pytest

from scenarios.campaigns.execute import TIMING_COLUMNS
from tests.processes import child, script

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]  # whole campaigns: minutes on a loaded machine
ROVER_BENCH = script("rover-bench")
TINY = """
[campaign]
name = "tiny"
scenario = "slip_ramp"
seeds = {seeds}

[set]
"scenario.duration_s" = 1.0
"tilt.reference" = "none"
"tilt.plan" = "hold"
"tilt.start_deg" = 85.0
"estimator.slip" = false
"terrain.params.rock_radius_m" = [0.9, 1.0]
"lrf.preset" = "ideal"

[grid]
{grid}

[[criteria]]
metric = "lines_lost"
op = "=="
value = 0
text = "no scan line is lost"
"""


NO_ROCKS = '\n"terrain.params.n_rocks" = [0]'
"""A grid line: no rocks (the campaign's rock radius is set too large to place any)."""


def campaign_file(tmp_path: Path, grid: str, seeds: str = "[1, 2]") -> Path:
    path = tmp_path / "tiny.toml"
    path.write_text(TINY.format(grid=grid, seeds=seeds), encoding="utf-8")
    return path


def run_cli(path: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([ROVER_BENCH, "campaign", str(path), "--out", str(out), *extra],
                          capture_output=True, text=True, timeout=400)


def started_cli(path: Path, out: Path, *extra: str):
    """The campaign command as a child process for a with-block; killed by its own pid if still running."""
    return child([ROVER_BENCH, "campaign", str(path), "--out", str(out), *extra], how=signal.SIGKILL,
                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def run_on_terminal(path: Path, out: Path, *extra: str) -> tuple[int, str]:
    """Run the command with its stderr on a pty of 100 columns (a terminal); exit code and what it showed."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))
    chunks: list[bytes] = []
    reader = threading.Thread(target=_drain, args=(master, chunks))
    reader.start()
    try:
        proc = subprocess.run([ROVER_BENCH, "campaign", str(path), "--out", str(out), *extra],
                              stdout=subprocess.DEVNULL, stderr=slave, timeout=400)
    finally:
        os.close(slave)
        reader.join(timeout=30)
        os.close(master)
    return proc.returncode, b"".join(chunks).decode(errors="replace")


def _drain(fd: int, chunks: list[bytes]) -> None:
    while True:
        try:
            data = os.read(fd, 4096)
        except OSError:  # the slave side closed
            return
        if not data:
            return
        chunks.append(data)


def wait_for(predicate, timeout_s: float = 300.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.1)


def parts(out: Path) -> dict[str, int]:
    """Stored part files and their modification times (ns)."""
    return {p.name: p.stat().st_mtime_ns for p in (out / "parts").glob("*.parquet")}


def rows_by(out: Path, pid: int) -> int:
    """Stored rows that the worker process ``pid`` ran."""
    return sum(int(pd.read_parquet(p)["worker"].str.endswith(f":{pid}").sum())
               for p in (out / "parts").glob("*.parquet"))


def comparable(table: pd.DataFrame) -> pd.DataFrame:
    return table.drop(columns=[c for c in TIMING_COLUMNS if c in table]).reset_index(drop=True)


def test_same_table_on_one_and_two_workers_with_error_rows(tmp_path):
    # 50 rocks of 0.9 m: accepted by the format, refused by the generator at run time
    path = campaign_file(tmp_path, '"terrain.params.n_rocks" = [0, 50]')
    one = run_cli(path, tmp_path / "w1", "--workers", "1")
    two = run_cli(path, tmp_path / "w2", "--workers", "2")
    for proc in (one, two):
        assert proc.returncode == 3, proc.stderr  # the 50-rock runs raise: error rows, exit 3
        assert "2 run(s) raised" in proc.stderr
    t1 = pd.read_parquet(tmp_path / "w1" / "results.parquet")
    t2 = pd.read_parquet(tmp_path / "w2" / "results.parquet")
    assert len(t1) == 4 and list(t1["run"]) == [0, 1, 2, 3]
    pd.testing.assert_frame_equal(comparable(t1), comparable(t2))
    assert t2["worker"].nunique() == 2
    bad = t1[t1["terrain.params.n_rocks"] == 50]
    assert (bad["status"] == "error").all() and not bad["passed"].any()
    assert bad["traceback"].str.contains("could not place n_rocks=50").all()
    good = t1[t1["status"] != "error"]
    assert len(good) == 2 and (good["moving_lines"] > 10).all()
    summary = pd.read_parquet(tmp_path / "w1" / "summary.parquet").set_index(["parameter", "value"])
    assert summary.loc[("terrain.params.n_rocks", "50"), "errors"] == 2
    assert summary.loc[("all", "all"), "runs"] == 4
    # the tables are as readable as the CSV beside them (the user's umask), not private to their writer
    out = tmp_path / "w1"
    mode = (out / "summary.csv").stat().st_mode & 0o777
    for table in (out / "results.parquet", out / "summary.parquet", *(out / "parts").glob("*.parquet")):
        assert table.stat().st_mode & 0o777 == mode, table


def test_an_interrupted_campaign_resumes_without_repeating_runs(tmp_path):
    path = campaign_file(tmp_path, '"lrf.noise_mm" = [1.0]' + NO_ROCKS, seeds="[1, 2, 3]")
    out = tmp_path / "out"
    with started_cli(path, out, "--workers", "1") as proc:
        wait_for(lambda: len(parts(out)) >= 1)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in err and "run the same command again" in err
    before = parts(out)
    assert 1 <= len(before) < 3
    again = run_cli(path, out, "--workers", "2")
    assert again.returncode == 0, again.stderr
    assert f"{len(before)} already stored, {3 - len(before)} run now" in again.stdout
    after = parts(out)
    assert len(after) == 3 and all(after[name] == mtime for name, mtime in before.items())
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 3 and table["key"].is_unique and (table["status"] != "error").all()
    third = run_cli(path, out)
    assert third.returncode == 0 and "3 already stored, 0 run now" in third.stdout
    assert parts(out) == after


def test_a_worker_killed_mid_run_loses_no_row_and_duplicates_none(tmp_path):
    path = campaign_file(tmp_path, '"lrf.noise_mm" = [1.0, 2.0]' + NO_ROCKS, seeds="[1, 2]")
    out = tmp_path / "out"
    with started_cli(path, out, "--workers", "2") as proc:
        wait_for(lambda: (out / "cluster.json").exists() and len(parts(out)) >= 1)
        first = pd.read_parquet(next((out / "parts").glob("*.parquet")))["worker"][0]
        pids = json.loads((out / "cluster.json").read_text())["workers"].values()
        victim = next(p for p in pids if not first.endswith(f":{p}"))  # most likely still on its first run
        os.kill(victim, signal.SIGKILL)
        time.sleep(3.0)  # a result the victim sent just before it died is stored by now, or never
        by_victim = rows_by(out, victim)
        _, err = proc.communicate(timeout=400)
    assert proc.returncode == 0, err
    table = pd.read_parquet(out / "results.parquet")
    assert len(table) == 4 and table["key"].is_unique and sorted(table["run"]) == list(range(4))
    assert (table["status"] != "error").all(), table[["status", "error"]]
    assert len(parts(out)) == 4
    assert table["worker"].str.endswith(f":{victim}").sum() == by_victim  # nothing more from the dead worker
    # Which worker ran the rest is the scheduler's choice (the survivor may take all of them).


def test_scheduler_runs_on_an_existing_cluster(tmp_path):
    dask = script("dask")
    sched_file = tmp_path / "scheduler.json"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "timeout_s": 30}
    with (child([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                 "--scheduler-file", str(sched_file)], **quiet),
          ExitStack() as workers):
        wait_for(lambda: sched_file.exists() and sched_file.stat().st_size > 0, 120)
        workers.enter_context(child([dask, "worker", "--scheduler-file", str(sched_file), "--nworkers", "1",
                                     "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"], **quiet))
        address = json.loads(sched_file.read_text())["address"]
        path = campaign_file(tmp_path, '"lrf.noise_mm" = [1.0]' + NO_ROCKS, seeds="[1, 2]")
        code, terminal = run_on_terminal(path, tmp_path / "out", "--scheduler", address)
        assert code == 0, terminal
        assert "tiny: 100%" in terminal and "2/2" in terminal  # the progress bar, on a terminal
        table = pd.read_parquet(tmp_path / "out" / "results.parquet")
        assert len(table) == 2 and (table["status"] != "error").all()
        assert table["worker"].nunique() == 1  # the one worker of that cluster
        assert json.loads((tmp_path / "out" / "cluster.json").read_text())["scheduler"] == address
