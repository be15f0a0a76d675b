"""Headless Chromium (Debian's ``chromium`` and ``chromium-driver``, which ``make test`` installs) driven by
Selenium, offline: no first-run, sync, component updates, QUIC or background networking, a fresh profile
in a temporary folder. Used by the report's browser tests and by tools/report_screenshots.py."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage")
"""Chromium's command line: headless, as root in a container, and never reaching the network itself."""
IMAGES_JS = "return Array.from(document.images).map(i => [i.alt, i.complete, i.naturalWidth]);"


def missing() -> str | None:
    """Why the browser cannot run here (None when it can)."""
    for path in (CHROMIUM, CHROMEDRIVER):
        if not Path(path).exists() and shutil.which(Path(path).name) is None:
            return f"{path} is not installed (make test installs Debian's chromium and chromium-driver)"
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (the test extra of setup.cfg)"
    return None


def chromium(profile_dir: Path, width: int = 1280, height: int = 1600) -> Any:
    """A headless Chromium WebDriver with a fresh profile in ``profile_dir`` (quit it when done)."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (*FLAGS, f"--user-data-dir={profile_dir}", f"--window-size={width},{height}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    service = Service(executable_path=shutil.which("chromedriver") or CHROMEDRIVER)
    return webdriver.Chrome(service=service, options=options)


def open_page(driver: Any, path: Path) -> None:
    """Load a local file and wait until it and its images have loaded."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(path.resolve().as_uri())
    WebDriverWait(driver, 60).until(lambda d: d.execute_script(
        "return document.readyState === 'complete' && Array.from(document.images).every(i => i.complete);"))


def images(driver: Any) -> list[tuple[str, bool, int]]:
    """Every image of the page: its alt text, whether it finished loading, its natural width (0: broken)."""
    return [tuple(row) for row in driver.execute_script(IMAGES_JS)]


def console_errors(driver: Any) -> list[str]:
    """The console's errors since the last call (SEVERE entries of the browser log)."""
    return [f"{e.get('level')}: {e.get('message')}" for e in driver.get_log("browser")
            if e.get("level") == "SEVERE"]


def full_page_png(driver: Any, width: int = 1280, max_height: int = 16000) -> bytes:
    """A screenshot of the whole page (the window grown to the page's height, at most ``max_height``)."""
    height = int(driver.execute_script("return document.documentElement.scrollHeight;"))
    driver.set_window_size(width, min(max(height, 400), max_height))
    png: bytes = driver.get_screenshot_as_png()
    return png
