"""A bad command key file, given to each console script that takes one, ends it with exit 2 and one message
naming the file, what was found and what is allowed (as ssh refuses a private key), never a traceback:
a file group or others may read (0644, 0666), a key under 16 bytes, a key of one byte repeated (all
zero), a file that is not ASCII (not UTF-8 either)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from tests.processes import script

GOOD = bytes(range(7, 39)).hex()
BAD_KEYS = {
    "readable_by_others": (GOOD, 0o666, "mode 0666 lets group or others read or write the key; allowed 0600"),
    "readable_by_group": (GOOD, 0o640, "mode 0640 lets group or others"),
    "short": ("ab" * 15, 0o600, "15 bytes, allowed at least 16"),
    "all_zero": ("00" * 32, 0o600, "every byte is 0x00, allowed random bytes"),
    "not_utf8": (b"\xff\xfe\x00" + GOOD.encode(), 0o600, "not ASCII text (byte 0xff at offset 0)"),
}


def _key(tmp_path: Path, name: str) -> Path:
    text, mode, _ = BAD_KEYS[name]
    path = tmp_path / "command.key"
    path.write_bytes(text if isinstance(text, bytes) else text.encode("ascii"))
    path.chmod(mode)
    return path


def _onboard(tmp_path: Path, key: Path) -> list[str]:
    config = tmp_path / "onboard.toml"
    config.write_text(f'[lrf]\nurl = "socket://127.0.0.1:9"\n[can]\ninterface = "slcan"\n'
                      f'channel = "{tmp_path / "no-adapter"}"\n[output]\ndir = "{tmp_path / "out"}"\n'
                      f'[telemetry]\ncommand_port = 0\nkey_file = "{key}"\n', encoding="utf-8")
    return [script("rover-onboard"), "--config", str(config)]


def _bench_run(tmp_path: Path, key: Path) -> list[str]:
    return [script("rover-bench"), "run", "slip_ramp", "--key-file", str(key), "--out", str(tmp_path / "run")]


def _gse(tmp_path: Path, key: Path) -> list[str]:
    return [script("rover-gse"), "--listen", "127.0.0.1:0", "--key-file", str(key)]


@pytest.mark.parametrize("command", [_onboard, _bench_run, _gse], ids=["rover-onboard", "rover-bench run",
                                                                       "rover-gse"])
@pytest.mark.parametrize("bad", sorted(BAD_KEYS))
def test_a_bad_key_file_is_exit_2_with_a_message_naming_it(tmp_path, command, bad):
    key = _key(tmp_path, bad)
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "XDG_STATE_HOME": str(tmp_path / "state")}
    run = subprocess.run(command(tmp_path, key), capture_output=True, text=True, timeout=180, env=env)
    err = run.stderr
    assert run.returncode == 2, (run.returncode, err[-2000:])
    assert str(key) in err and BAD_KEYS[bad][2] in err and "Traceback" not in err, err[-2000:]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())   # before any device
    assert not (tmp_path / "run").exists() or not any((tmp_path / "run").rglob("result.json"))
