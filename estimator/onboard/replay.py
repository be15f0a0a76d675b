"""``rover-onboard --replay FILE``: the onboard estimator re-run on a recording's raw device traffic.

No simulator and no ports: the drivers open ``replay://lrf`` and ``replay://can``
(estimator.drivers.protocol_replay), which play back the bytes the devices sent in the recorded
run, in capture order. The onboard config comes from the recording (its ``onboard_config``
metadata) unless ``--config`` names one; the device URLs are replaced, telemetry is off unless the
given config turns it on, and the results go to ``--out``. A damaged recording replays up to the
damage; the summary's ``replay`` section says what was read.
"""

from __future__ import annotations

import logging
import threading
import tomllib
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.onboard.config import OnboardConfig, config_from_dict, read_config_toml
from estimator.protocols import recording as rc
from estimator.validation import loads_toml

log = logging.getLogger("rover-onboard.replay")


def replay_config(rec: rc.Recording, out_dir: Path, config: Path | None = None) -> OnboardConfig:
    """The onboard config of a replay: the recorded (or given) one with replay ports and ``out_dir``."""
    if config is not None:
        data = read_config_toml(config)
    else:
        text = rec.metadata.get("onboard_config", {}).get("text")
        if text is None:
            raise ConfigError(f"{rec.path}: no onboard_config in the recording; give --config FILE")
        try:
            data = loads_toml(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{rec.path}: the recorded onboard_config is not valid TOML: {exc}") from exc
        data["telemetry"] = {"enabled": False}
    data["lrf"] = {**data.get("lrf", {}), "url": "replay://lrf"}
    data["can"] = {**data.get("can", {}), "interface": "slcan", "channel": "replay://can"}
    if data.get("attitude", {}).get("interface") == "serial":
        data["attitude"] = {**data["attitude"], "url": "replay://amu"}
    data["output"] = {"dir": str(out_dir)}
    data.get("onboard", {}).pop("record_receive_times", None)  # HIL recordings of 0.1.0 carry this flag
    return config_from_dict(data, f"{rec.path} (replay)")


def run_replay(path: Path, out_dir: Path, config: Path | None = None,
               stop: threading.Event | None = None) -> dict[str, Any]:
    """Replay a recording through the onboard program; returns its summary (with a ``replay`` part)."""
    from estimator.drivers import protocol_replay
    from estimator.onboard.app import OnboardApp
    from estimator.onboard.devices import open_devices
    from estimator.onboard.results import write_summary

    rec = rc.read_recording(path)
    cfg = replay_config(rec, Path(out_dir), config)
    stop = stop or threading.Event()
    wanted = {rc.raw_topic(port, "from_device") for port in rc.RAW_PORTS}
    chunks = [(m.topic.split("/")[2], m.data) for m in rec.messages if m.topic in wanted]
    if not chunks:
        raise ConfigError(f"{path}: no raw device traffic recorded (channels {', '.join(rc.RAW_TOPICS)})")
    ended = threading.Event()
    source = protocol_replay.ReplaySource(chunks, on_end=ended.set)
    protocol_replay.install(source)
    devices = open_devices(cfg)
    app = OnboardApp(cfg, devices.lrf, devices.can, stop)
    watcher = _EndWatch(app, ended, stop)
    try:
        summary = app.run()
    finally:
        watcher.done()
        devices.close()
    summary["replay"] = {"recording": str(path), "damaged": rec.damaged, "damage": rec.damage,
                         "complete": rec.complete, "chunks": len(chunks),
                         "bytes": sum(len(d) for _, d in chunks), "ended_by": app.stopped_by}
    write_summary(Path(out_dir), summary)
    return summary


class _EndWatch:
    """Stops the app a few passes after the recording ran dry (a truncated run never ends its plan)."""

    PASSES_AFTER_END = 50

    def __init__(self, app: Any, ended: threading.Event, stop: threading.Event) -> None:
        self._step = app.step
        self._count = 0
        self._ended, self._stop = ended, stop

        def step() -> None:
            self._step()
            if self._ended.is_set():
                self._count += 1
                if self._count >= self.PASSES_AFTER_END:
                    self._stop.set()
        self._app = app
        app.step = step

    def done(self) -> None:
        """Put the app's step back."""
        self._app.step = self._step


def replay_main(path: Path, out_dir: Path | None, config: Path | None) -> int:
    """The ``--replay`` entry: 0 on success, 2 for a bad recording or config."""
    import sys

    out = out_dir or Path(path).with_suffix("").parent / "replay"
    try:
        summary = run_replay(Path(path), out, config)
    except ConfigError as exc:
        print(f"rover-onboard: error: {exc}", file=sys.stderr)
        return 2
    rep = summary["replay"]
    print(f"rover-onboard: replay done ({rep['ended_by']}), lines {summary['lines_processed']}, "
          f"recording {'damaged: ' + rep['damage'] if rep['damaged'] else 'complete'}; results in {out}",
          file=sys.stderr)
    return 0
