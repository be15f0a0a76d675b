"""``rover-gse``: the ground-support tool, live on the downlink or replaying a recording (also headless)."""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from estimator.errors import ConfigError, PortError
from estimator.protocols.endpoints import format_endpoint
from estimator.protocols.telemetry import LEVEL_THRESHOLDS
from gse.models.limits import load_limits

if TYPE_CHECKING:  # Qt is imported only when a window is made (--help needs none)
    from PySide6 import QtCore

    from gse.link.replay import Player
    from gse.ui.window import MainWindow

EXIT_OK, EXIT_USAGE = 0, 2
SCREENSHOT_PARTS = {"window": "", "risk": "risk", "alarms": "alarms", "health": "health_panel",
                    "plots": "plots", "terrain": "terrain", "tabs": "tabs", "commands": "commands_panel",
                    "events": "events_panel"}
"""--screenshot-part: the part of the window a headless screenshot shows (its attribute of the window)."""
DEFAULT_THRESHOLDS = ",".join(f"{v:g}" for v in LEVEL_THRESHOLDS.values())
"""--thresholds' default, the onboard's default [alarm] levels: \"0.3,0.5,0.9\"."""


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(prog="rover-gse", description=__doc__)
    p.add_argument("--listen", default="127.0.0.1:10950", help="downlink UDP address (default loopback)")
    p.add_argument("--rover", default="127.0.0.1:10951", help="the rover's command address")
    p.add_argument("--key-file", help="command key file (hex); else the variable named by --key-env")
    p.add_argument("--key-env", default="ROVER_COMMAND_KEY", help="variable holding the command key (hex)")
    p.add_argument("--stale-after", type=float, default=1.5,
                   help="seconds without telemetry before STALE (the rover sends a status every second)")
    p.add_argument("--thresholds", default=None,
                   help=f"caution,warning,stuck slip limits (lines; default the limits file's [slip], by "
                        f"default {DEFAULT_THRESHOLDS})")
    p.add_argument("--limits", type=Path, metavar="FILE",
                   help="the limit set (TOML: slip levels, tip-over angles, limits on any channel; default "
                        "the one shipped in gse/limits_default.toml)")
    p.add_argument("--replay", type=Path, help="play a recording (MCAP) into the displays")
    p.add_argument("--speed", type=float, default=None,
                   help="replay speed (default 1; headless: as fast as it goes unless given, then paced)")
    p.add_argument("--seek", type=float, help="replay: start at this play time (s); headless: play to it, "
                   "then the screenshot and summary show that moment")
    p.add_argument("--tab", help="the tab shown: live, scenarios, alarm history, link (the start will do)")
    p.add_argument("--screenshot", type=Path, help="headless: play all, save a PNG of the window, exit")
    p.add_argument("--summary-json", type=Path,
                   help="with --replay: headless, play all, write what the tool showed, exit; live: write it "
                        "when the tool closes")
    p.add_argument("--size", default="1400x900", help="window size WxH")
    p.add_argument("--screenshot-part", default="window", choices=SCREENSHOT_PARTS,
                   help="headless: what --screenshot shows (default the whole window)")
    p.add_argument("--archive", type=Path, metavar="DIR",
                   help="live: the folder under which each session's archive folder is made (default "
                        "$XDG_STATE_HOME/rover-gse/sessions, else ~/.local/state/rover-gse/sessions)")
    p.add_argument("--no-archive", action="store_true", help="live: do not archive the session")
    p.add_argument("--reply-timeout", type=float, default=None,
                   help="seconds a command waits for its reply before it is sent again (default 2; 3 tries: "
                        "NO REPLY after 3 x this)")
    p.add_argument("--done-timeout", type=float, default=None,
                   help="seconds after its reply within which a command's effect must show in the rover's "
                        "status packet (default 5), else NOT DONE")
    return p


def _thresholds(text: str | None) -> dict[int, float]:
    if text is None:
        return dict(LEVEL_THRESHOLDS)
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or not 0.0 <= values[0] < values[1] < values[2] <= 1.0:
        raise ConfigError(f"--thresholds {text!r}: allowed three increasing slip ratios in 0..1 (as the "
                          f"onboard's [alarm] caution, warning, stuck), e.g. {DEFAULT_THRESHOLDS}")
    return dict(zip((1, 2, 3), values, strict=True))


def _size(text: str) -> tuple[int, int]:
    w, _, h = text.partition("x")
    if not (w.isdigit() and h.isdigit() and 200 <= int(w) <= 8000 and 200 <= int(h) <= 8000):
        raise ConfigError(f"--size {text!r}: allowed WxH in pixels, 200..8000 each, e.g. 1400x900")
    return int(w), int(h)


def _stale_after(value: float) -> float:
    if not (math.isfinite(value) and value > 0):
        raise ConfigError(f"--stale-after {value!r}: allowed a number of seconds > 0, e.g. 2")
    return value


def _output(path: Path | None, option: str) -> None:
    """Refuse an output path that cannot be written, before any work."""
    if path is None:
        return
    if path.is_dir():
        raise ConfigError(f"{option} {path}: is a directory; allowed a file path")
    existed = path.exists()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
        if not existed:
            path.unlink()                  # written only once the replay has played
    except OSError as exc:
        raise ConfigError(f"{option} {path}: cannot be written ({exc.strerror or exc})") from exc


def main(argv: Sequence[str] | None = None) -> int:
    """Run the tool; returns the exit code."""
    args = build_parser().parse_args(argv)
    headless = args.screenshot is not None or (args.summary_json is not None and args.replay is not None)
    try:
        if args.screenshot is not None and args.replay is None:
            raise ConfigError("--screenshot and a headless summary need --replay FILE (live, "
                              "--summary-json is written when the tool closes)")
        thresholds, size = _thresholds(args.thresholds), _size(args.size)
        args.limit_set = load_limits(args.limits)      # the file's errors: ConfigError, exit 2
        if args.thresholds is None:                     # the limits file's slip levels
            thresholds = args.limit_set.slip.levels()
        _stale_after(args.stale_after)
        for option in ("reply_timeout", "done_timeout"):
            value = getattr(args, option)
            if value is not None and not (math.isfinite(value) and 0 < value <= 3600):
                name = option.replace("_", "-")
                raise ConfigError(f"--{name} {value!r}: allowed seconds in (0, 3600], e.g. 2")
        if args.archive is not None and args.no_archive:
            raise ConfigError("--archive and --no-archive: give one of them")
        _output(args.screenshot, "--screenshot")
        _output(args.summary_json, "--summary-json")
        if headless:
            os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")
        return _run(args, thresholds, size, headless)
    except (ConfigError, PortError) as exc:
        print(f"rover-gse: error: {exc}", file=sys.stderr)
        return EXIT_USAGE


def _run(args: argparse.Namespace, thresholds: dict[int, float], size: tuple[int, int],
         headless: bool) -> int:
    from PySide6 import QtWidgets

    from gse.link.replay import Player

    player = Player.open(args.replay) if args.replay is not None else None
    if player is not None:
        player.set_speed(1.0 if args.speed is None else args.speed)
    if args.seek is not None and not (math.isfinite(args.seek) and args.seek >= 0):
        raise ConfigError(f"--seek {args.seek!r}: allowed a play time in seconds >= 0, e.g. 12.5")
    app = QtWidgets.QApplication.instance() or QtWidgets.QApplication(["rover-gse"])
    window = _window(args, thresholds, player)
    window.use_limits(args.limit_set)
    window.resize(*size)
    if args.tab is not None:
        window.show_tab(args.tab)
    if headless and player is not None:  # main() refuses a headless run without --replay
        return _headless(app, window, player, args)
    _close_on_signals(window)
    if args.summary_json is not None:
        window.on_close.append(lambda: _write_summary(window, args.summary_json, _live_info(window)))
    window.show()
    archive = window.archive
    if window.downlink is not None:         # the address (a --listen port 0 is chosen now) and the uplink
        host, port = window.downlink.address[:2]
        signed = window.uplink is not None and window.uplink.enabled
        print(f"rover-gse: telemetry on {host}:{port}, commands to {args.rover} "
              f"({'signed' if signed else 'off: no command key'})"
              + (f"; telemetry checked: tagged, from {window.downlink.allow_from} only" if signed else ""),
              flush=True)
        print(f"rover-gse: session archive in {archive.folder}" if archive is not None
              else "rover-gse: session archive off (--no-archive)", flush=True)
    return app.exec()


def _close_on_signals(window: MainWindow) -> None:
    """SIGINT (Ctrl-C) and SIGTERM close the window as its close button does: a scenario run it started is
    stopped and its sockets are closed, then the tool exits 0. Qt's loop runs no Python while it waits, so a
    timer hands control to the interpreter every 200 ms for the handlers to run."""
    from PySide6 import QtCore

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: QtCore.QTimer.singleShot(0, window.close))   # run inside the loop
    timer = QtCore.QTimer(window)
    timer.timeout.connect(lambda: None)
    timer.start(200)
    window.signal_timer = timer


def _window(args: argparse.Namespace, thresholds: dict[int, float], player: Player | None) -> MainWindow:
    from gse.link.archive import SessionArchive, default_root
    from gse.link.downlink import Downlink
    from gse.link.uplink import Uplink, load_ring, state_file_for, warn_if_exposed
    from gse.ui.replay import ReplayController
    from gse.ui.window import MainWindow

    if player is not None:
        window = MainWindow(stale_after_s=args.stale_after, thresholds=thresholds)
        if not (args.screenshot or args.summary_json):
            controller = ReplayController(window, player)
            if args.seek is not None:
                controller.seek(args.seek)
        return window
    ring = load_ring(args.key_file, args.key_env)     # the key file's checks: ConfigError, exit 2
    key = None if ring is None else ring.signing.secret
    timeouts = {} if args.reply_timeout is None else {"reply_timeout_s": args.reply_timeout}
    uplink = Uplink(ring, args.rover, state_file=None if ring is None else state_file_for(ring), **timeouts)
    warn_if_exposed(args.listen, "--listen")
    # with a key, telemetry must be tagged with it and come from the rover's host
    downlink = Downlink(args.listen, allow_from=None if key is None else uplink.rover[0])
    archive = None
    if not args.no_archive:                # from the first datagram on
        try:
            archive = SessionArchive(args.archive if args.archive is not None else default_root())
        except ConfigError:
            downlink.close()
            raise
        downlink.tap = archive.received
    window = MainWindow(downlink=downlink, uplink=uplink, stale_after_s=args.stale_after,
                        thresholds=thresholds, telemetry_key=ring)      # a tag of any key of the ring
    if args.done_timeout is not None:
        window.tracker.done_timeout_s = args.done_timeout
    if archive is not None:
        window.attach_archive(archive)
    return window


def _headless(app: QtCore.QCoreApplication, window: MainWindow, player: Player,
              args: argparse.Namespace) -> int:
    from gse.ui.replay import play_headless

    window.show()
    app.processEvents()
    play_headless(window, player, seek_s=args.seek, speed=args.speed)
    app.processEvents()
    rec = player.recording
    info = {"path": str(args.replay), "damaged": rec.damaged, "damage": player.damage,
            "complete": rec.complete, "messages": len(rec.messages), "packets_played": player.pos,
            "seek_s": args.seek, "play_time_s": player.clock_s,
            "tab": window.tabs.tabText(window.tabs.currentIndex()),
            "commands": player.commands}
    if args.screenshot is not None:
        args.screenshot.parent.mkdir(parents=True, exist_ok=True)
        name = SCREENSHOT_PARTS[args.screenshot_part]
        part = getattr(window, name) if name else window
        if window.tabs.indexOf(part) >= 0:          # a tab's page (commands, events): that tab shown
            window.tabs.setCurrentWidget(part)
            app.processEvents()
        if not part.grab().save(str(args.screenshot), "PNG", 0):   # 0: the smallest PNG
            raise ConfigError(f"--screenshot {args.screenshot}: the PNG could not be written")
    if args.summary_json is not None:
        _write_summary(window, args.summary_json, info)
    window.close()
    return EXIT_OK


def _live_info(window: MainWindow) -> dict[str, object]:
    """The summary's "recording" part of a live tool: where it listened, its redraws, what it refused."""
    d = window.downlink
    return {"live": True, "listen": None if d is None else format_endpoint(*d.address[:2]),
            "redraws": window.redraws, "authenticated": window.ground.gate.authenticated,
            "refused_source_last": None if d is None else d.last_refused_from}


def _write_summary(window: MainWindow, path: Path, info: dict[str, object]) -> None:
    """What the tool showed, as JSON (gse.models.summary)."""
    from gse.models.summary import build_summary

    path.parent.mkdir(parents=True, exist_ok=True)
    summary = build_summary(window.ground, info)
    summary["command_log"] = window.tracker.summary()
    summary["command_alarms"] = window.tracker.alarm_summary()
    summary["events"] = [json.loads(e.to_json()) for e in window.events.entries]
    if window.archive is not None:
        summary["archive"] = {"folder": str(window.archive.folder), "problem": window.archive.problem,
                              "messages": window.archive.counts}
    path.write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")


if __name__ == "__main__":
    sys.exit(main())
