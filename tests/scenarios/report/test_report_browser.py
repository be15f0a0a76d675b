"""report.html and index.html of a real suite run, loaded in headless Chromium: every image has loaded,
the console has no error, and the index alone says which criterion failed, by how much, with the figure.

The suite, through the console script as a user's CI runs it: three short direct runs of flat_standing,
one that passes, one with 60 mm of range noise that fails its mesh-error criterion (about 45 mm against
5 mm), and one that crashes (a file where its runner makes a folder). Skipped only when Chromium is not
installed (``make test`` installs it).
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import pytest

from tests.processes import script
from tests.scenarios.report import browser

SUITE = """[suite]
name = "mini"
description = "three short direct runs: one passes, one fails its mesh error, one crashes"

[[runs]]
scenario = "flat_standing"
name = "good"
set = { "scenario.duration_s" = 3.0, "tilt.start_deg" = 40.0 }

[[runs]]
scenario = "flat_standing"
name = "noisy"
set = { "scenario.duration_s" = 3.0, "tilt.start_deg" = 40.0, "lrf.noise_mm" = 60.0 }

[[runs]]
scenario = "flat_standing"
name = "crash"
set = { "scenario.duration_s" = 3.0, "tilt.start_deg" = 40.0 }
"""

pytestmark = [pytest.mark.slow, pytest.mark.skipif(browser.missing() is not None,
                                                   reason=str(browser.missing()))]


@pytest.fixture(scope="module")
def suite_out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The folder of one real run of the mini suite (exit 3: a run crashed)."""
    root = tmp_path_factory.mktemp("report_suite")
    (root / "mini.toml").write_text(SUITE, encoding="utf-8")
    out = root / "out"
    (out / "crash").mkdir(parents=True)
    (out / "crash" / "onboard").write_text("a file where the runner makes its onboard folder")
    command = [script("rover-bench"), "run", "--suite", str(root / "mini.toml"), "--out", str(out),
               "--jobs", "2"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600, check=False,
                          env=dict(os.environ, CI="true"))
    assert done.returncode == 3, done.stdout + done.stderr
    assert f"index: {out / 'index.html'}" in done.stdout
    return out


@pytest.fixture
def driver(tmp_path: Path):
    chrome = browser.chromium(tmp_path / "profile")
    try:
        yield chrome
    finally:
        chrome.quit()


def _loaded(driver, page: Path) -> list[tuple[str, bool, int]]:
    browser.open_page(driver, page)
    shown = browser.images(driver)
    broken = [alt for alt, complete, width in shown if not complete or width <= 0]
    assert not broken, f"{page}: images that did not load: {broken}"
    assert browser.console_errors(driver) == [], page
    return shown


def test_the_index_loads_and_says_which_criterion_failed_by_how_much_with_its_figure(suite_out, driver):
    shown = _loaded(driver, suite_out / "index.html")
    assert [alt for alt, _, _ in shown] == ["Mesh error (as the paper's Figure 9)"]  # noisy's failed one
    text = driver.find_element("tag name", "body").text
    rows = {r.find_element("tag name", "a").text: r.text
            for r in driver.find_elements("css selector", "tbody tr") if r.find_elements("tag name", "a")}
    assert "PASS" in rows["good"] and "FAIL" in rows["noisy"] and "ERROR" in rows["crash"]
    measured = json.loads((suite_out / "noisy" / "result.json").read_text())["criteria"][0]["value"]
    said = f"compensated_mesh_error_mm measured {measured:.4g} mm, limit <= 5 mm: {measured - 5:.4g} mm over"
    assert said in rows["noisy"]
    assert "could not run: FileExistsError" in rows["crash"]
    assert "Traceback of crash" in text and "Traceback (most recent call last)" in text
    thumb = driver.find_element("css selector", "img.thumb").find_element("xpath", "..")
    assert thumb.get_attribute("href").endswith("noisy/report.html#fig-mesh_errors")


@pytest.mark.parametrize("run", ["good", "noisy", "crash"])
def test_each_report_loads_with_every_figure_and_no_console_error(suite_out, driver, run):
    shown = _loaded(driver, suite_out / run / "report.html")
    text = driver.find_element("tag name", "body").text
    assert "Criteria: " in text and "Provenance" in text
    if run == "crash":  # the suite's page of a run that could not run: its traceback, no broken image
        assert "Traceback (most recent call last)" in text and "FileExistsError" in text
        assert "Figure not available: the run wrote no reconstruction.npz" in text
        return
    titles = {alt for alt, _, _ in shown}
    assert {"The criteria against their limits", "Height maps (as the paper's Figure 7)",
            "Mesh error (as the paper's Figure 9)", "Attitude and tilt over time",
            "Scan lines per second"} <= titles
    assert "Not in this run: travel and slip against the truth: the run estimated no slip" in text
    failed = driver.find_elements("css selector", "tr.failed")
    assert len(failed) == (1 if run == "noisy" else 0)


def test_a_campaign_index_loads_with_its_plots_its_error_row_and_no_console_error(driver, tmp_path):
    from scenarios.report.campaign_index import write_campaign_index
    from tests.scenarios.report.test_campaign_index import made_folder

    shown = _loaded(driver, write_campaign_index(made_folder(tmp_path)))  # a table made by hand: quick
    assert [alt for alt, _, _ in shown] == ["Against slip.profile", "Against lrf.noise_mm"]
    text = driver.find_element("tag name", "body").text
    assert "Errors: 1 of 18 runs could not run" in text and "ValueError: made to fail" in text
    assert len(driver.find_elements("css selector", "tr.errored")) >= 2  # its summary rows and its error row
