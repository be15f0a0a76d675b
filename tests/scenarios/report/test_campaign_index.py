"""A campaign's index.html: from a real tiny campaign run through the console script on a LocalCluster (its
summary table, a row per run, the figures as PNGs that decode, an error row with its error and traceback,
the provenance; rebuilt the same from the folder), and from a table made by hand (a random parameter
binned, a labelled axis in its own order, a delay that never came, a campaign folder without
campaign.json)."""

from __future__ import annotations

import base64
import io
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from PIL import Image

from scenarios.campaigns.store import RESULTS, write_table
from scenarios.report.campaign_index import INDEX_FILE, main, write_campaign_index
from tests.processes import script
from tests.scenarios.campaigns.test_campaign_run import TINY as CAMPAIGN

TINY = CAMPAIGN.format(grid='"terrain.params.n_rocks" = [0, 50]', seeds="[1, 2]")
"""Two rock counts x two seeds; 50 rocks of 0.9 m cannot be placed: error rows."""


def pngs(page: str) -> list[tuple[str, Image.Image]]:
    """Every embedded image of a page, decoded (alt text, image)."""
    out = []
    for src, alt in re.findall(r'<img[^>]*src="data:image/png;base64,([^"]*)"[^>]*alt="([^"]*)"', page):
        image = Image.open(io.BytesIO(base64.b64decode(src, validate=True)))
        image.load()
        out.append((alt, image))
    return out


def section(page: str, title: str) -> str:
    """The page from a heading that starts with ``title`` to the next h2."""
    start = page.index(f"<h2>{title}")
    end = page.find("<h2>", start + 4)
    return page[start: end if end > 0 else len(page)]


def body_rows(table_html: str) -> list[str]:
    """The rows of a table's body (the full-width rows under them left out)."""
    return re.findall(r'<tr(?: class="[a-z]*")?>(<td(?! colspan).*?)</tr>', table_html, flags=re.S)


@pytest.fixture(scope="module")
def campaign_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real tiny campaign: 4 runs on one local worker, 2 of them error rows (exit 3)."""
    root = tmp_path_factory.mktemp("campaign_index")
    (root / "tiny.toml").write_text(TINY, encoding="utf-8")
    out = root / "out"
    done = subprocess.run([script("rover-bench"), "campaign", str(root / "tiny.toml"), "--out", str(out),
                           "--workers", "1"], capture_output=True, text=True, timeout=600, check=False)
    assert done.returncode == 3, done.stdout + done.stderr
    assert f"index: {out / INDEX_FILE}" in done.stdout
    return out


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_a_real_campaign_writes_its_index_with_every_row_its_plots_and_its_error_rows(campaign_out):
    page = (campaign_out / INDEX_FILE).read_text(encoding="utf-8")
    table = pd.read_parquet(campaign_out / RESULTS)
    assert len(table) == 4
    assert "<script" not in page and "http://" not in page and "https://" not in page
    assert "Campaign tiny" in page and "2 could not run" in page and "ERROR" in page
    runs = body_rows(section(page, "Runs (4)"))
    assert len(runs) == 4
    for row, (_, r) in zip(runs, table.iterrows(), strict=True):
        assert f"<code>{r['key']}</code>" in row and f'badge {r["status"]}' in row
    errors = section(page, "Errors: 2 of 4 runs could not run")
    assert len(body_rows(errors)) == 2
    assert "could not place n_rocks=50" in errors and "Traceback of run" in errors
    assert "Traceback (most recent call last)" in errors
    summary = section(page, "Summary per parameter value")
    assert "terrain.params.n_rocks" in summary and "lines_lost: pass, median" in summary
    shown = pngs(page)
    assert [alt for alt, _ in shown] == ["Against terrain.params.n_rocks"]
    assert all(image.size[0] > 500 and image.size[1] > 200 for _, image in shown)
    provenance = section(page, "Provenance")
    record = json.loads((campaign_out / "campaign.json").read_text())
    commit = record["sessions"][0]["project"]["commit"]
    assert commit in provenance and record["campaign"]["file"]["sha256"] in provenance
    assert record["sessions"][0]["ran"] == 4 and record["campaign"]["axes"] == ["terrain.params.n_rocks"]


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_the_module_rebuilds_the_same_page_from_the_folder(campaign_out, tmp_path):
    before = (campaign_out / INDEX_FILE).read_text(encoding="utf-8")
    (campaign_out / INDEX_FILE).unlink()
    done = subprocess.run([sys.executable, "-m", "scenarios.report.campaign_index", str(campaign_out)],
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    assert (campaign_out / INDEX_FILE).read_text(encoding="utf-8") == before
    assert main([str(tmp_path)]) == 2  # no results.parquet: bad input


def made_folder(root: Path, *, with_record: bool = True) -> Path:
    """A campaign folder made by hand: a labelled grid axis, a random number, 3 seeds, an error row, a
    delay that never came (inf) and a criterion on it."""
    rng = np.random.default_rng(7)
    rows = []
    for i in range(18):
        profile = ["step", "ramp", "flat"][i % 3]
        error = i == 4
        delay = np.inf if i == 7 else float(rng.uniform(0.1, 0.6))
        row = {"run": i, "seed": i // 6, "slip.profile": profile, "lrf.noise_mm": float(rng.uniform(1, 5)),
               "key": f"k{i:02d}", "status": "error" if error else ("pass" if delay <= 0.5 else "fail"),
               "passed": not error and delay <= 0.5, "warning_delay_s": np.nan if error else delay,
               "slip_rmse": np.nan if error else float(rng.uniform(0.01, 0.05)),
               "ok.warning_delay_s": None if error else bool(delay <= 0.5),
               "error": "ValueError: made to fail" if error else None,
               "traceback": "Traceback (most recent call last):\nValueError: made to fail" if error else None,
               "wall_s": 1.5, "worker": "host:1"}
        rows.append(row)
    folder = root / "made"
    folder.mkdir()
    write_table(pd.DataFrame(rows), folder / RESULTS)
    if with_record:
        record = {"campaign": {"name": "made", "scenario": "slip_ramp",
                               "axes": ["slip.profile", "lrf.noise_mm"], "random_axes": ["lrf.noise_mm"],
                               "grid": {"slip.profile": ["step", "ramp", "flat"]},
                               "random": {"lrf.noise_mm": {"uniform": [1.0, 5.0]}}, "seeds": [0, 1, 2],
                               "require_pass_rate": 0.5, "file": {"path": "made.toml", "sha256": "ab" * 32},
                               "criteria": [{"metric": "warning_delay_s", "op": "<=", "value": 0.5,
                                             "text": "the warning in time"}]},
                  "sessions": [{"project": {"version": "0.3.0", "commit": "c0ffee", "tree": "clean"},
                                "host": {"cpu_count": 2, "started_utc": "2026-12-23T22:00:00+00:00"},
                                "ran": 18, "stored_before": 0, "planned": 18, "wall_s": 40.0}]}
        (folder / "campaign.json").write_text(json.dumps(record), encoding="utf-8")
    return folder


def test_a_made_table_gives_a_plot_per_parameter_binned_and_in_order_with_its_error_row(tmp_path):
    page = write_campaign_index(made_folder(tmp_path)).read_text(encoding="utf-8")
    assert [alt for alt, _ in pngs(page)] == ["Against slip.profile", "Against lrf.noise_mm"]
    summary = section(page, "Summary per parameter value")
    assert summary.index("<td>step</td>") < summary.index("<td>ramp</td>") < summary.index("<td>flat</td>")
    bins = re.findall(r"<td>lrf.noise_mm</td><td>(\([^<]*\])</td>", summary)
    assert len(bins) == 5 and bins == sorted(bins, key=lambda b: float(b[1:].split(",")[0]))
    assert "16 of 17 finite" in summary  # the delay that never came, the error row not counted
    assert "ValueError: made to fail" in section(page, "Errors: 1 of 18 runs could not run")
    assert len(body_rows(section(page, "Runs (18)"))) == 18
    assert "c0ffee" in section(page, "Provenance") and "binned in equal-width bins" in page
    assert "the warning in time" in section(page, "Parameters")


def test_a_folder_without_campaign_json_still_gives_its_page_saying_so(tmp_path):
    page = write_campaign_index(made_folder(tmp_path, with_record=False)).read_text(encoding="utf-8")
    assert [alt for alt, _ in pngs(page)] == ["Against slip.profile", "Against lrf.noise_mm"]
    assert "has no campaign.json" in page and "badge error" in page  # the error row, still
