"""Screenshots of a suite's index.html and of one run's report.html for the docs, taken in headless
Chromium (Debian's package, which ``make test`` installs) from a real run folder: no network, a fresh
profile in a temporary folder.

    python tools/report_screenshots.py SUITE_DIR/index.html docs/report_index.png [--height 1400]
    python tools/report_screenshots.py RUN_DIR/report.html docs/report_run.png --height 2600

The window is ``--width`` x ``--height`` CSS pixels (the page's top, for a long report); the PNG is scaled
to ``--scale-to`` pixels wide. Exit 0 when written, 2 when the page or Chromium is missing.
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
import tempfile
from pathlib import Path

CHROMIUM = "/usr/bin/chromium"
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--hide-scrollbars")


def screenshot(page: Path, out: Path, width: int, height: int, scale_to: int) -> Path:
    """Chromium's screenshot of the page's top width x height, scaled to ``scale_to`` wide."""
    from PIL import Image

    with tempfile.TemporaryDirectory() as profile:
        raw = Path(profile) / "shot.png"
        subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}",
                        f"--screenshot={raw}", page.resolve().as_uri()], check=True, timeout=120,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with Image.open(raw) as image:
            image = image.convert("RGB")
            if image.width > scale_to:
                image = image.resize((scale_to, round(image.height * scale_to / image.width)),
                                     Image.Resampling.LANCZOS)
            buffer = io.BytesIO()
            image.save(buffer, format="PNG", optimize=True)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_bytes(buffer.getvalue())
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("page", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--width", type=int, default=1200)
    parser.add_argument("--height", type=int, default=1400)
    parser.add_argument("--scale-to", type=int, default=1000)
    args = parser.parse_args(argv)
    if not args.page.is_file() or not Path(CHROMIUM).exists():
        print(f"error: {args.page if not args.page.is_file() else CHROMIUM} is missing", file=sys.stderr)
        return 2
    print(screenshot(args.page, args.out, args.width, args.height, args.scale_to))
    return 0


if __name__ == "__main__":
    sys.exit(main())
