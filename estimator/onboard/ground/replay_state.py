"""The uplink's anti-replay window kept across restarts, as COP-1 keeps V(R) and SDLS its ARSN.

One small JSON file (``[telemetry] replay_state_file``, by default OUT/replay_window.json beside the
onboard's outputs) holds, per key id, the last sequence number accepted and a fingerprint of that
key (HMAC-SHA256 of a label with the key: it names the key, it does not reveal it). It is read at
start: a key whose fingerprint matches goes on from its window, a new key starts a fresh one. It is
written atomically and fsync'd (file and folder) before an accepted command takes effect; a command
whose window cannot be saved is refused (``state_not_saved``). An unreadable or damaged file stops
the start (ConfigError): starting afresh would accept every old command again.
"""

from __future__ import annotations

import hashlib
import hmac
import json
import os
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError, PacketError
from estimator.onboard.atomic import write_atomic
from estimator.protocols.telemetry.commands import MAX_CMD_SEQ
from estimator.protocols.telemetry.keys import KeyRing

STATE_FILE = "replay_window.json"
"""Its name in the onboard's output folder when [telemetry] replay_state_file is not set."""
_LABEL = b"rover-bench command replay window v1"


def fingerprint(secret: bytes) -> str:
    """A key's name in the state file (16 hex digits; the key cannot be recovered from it)."""
    return hmac.new(secret, _LABEL, hashlib.sha256).hexdigest()[:16]


class ReplayState:
    """The persisted window of every key of a ring; ``windows`` feeds the CommandGate, ``commit`` its hook."""

    def __init__(self, path: str | Path, ring: KeyRing) -> None:
        self.path = Path(path)
        self.prints = {k.key_id: fingerprint(k.secret) for k in ring.keys}
        self.entries = self._read()
        self.windows = {kid: int(e["last_seq"]) for kid, e in self.entries.items()
                        if self.prints.get(kid) == e["fingerprint"]}
        self.saves = 0

    def _read(self) -> dict[int, dict[str, Any]]:
        if not self.path.exists():
            return {}
        where = f"telemetry.replay_state_file {self.path}"
        try:
            data = json.loads(self.path.read_text(encoding="utf-8"))
            entries: dict[int, dict[str, Any]] = {
                int(kid): {"fingerprint": str(e["fingerprint"]), "last_seq": int(e["last_seq"])}
                for kid, e in data["keys"].items()}
        except (OSError, UnicodeDecodeError, ValueError, KeyError, TypeError, AttributeError) as exc:
            raise ConfigError(f"{where}: cannot be read ({exc}); it holds the command window that refuses "
                              "replayed commands: restore it, or delete it to start a fresh window") from None
        if not all(0 <= e["last_seq"] <= MAX_CMD_SEQ for e in entries.values()):
            raise ConfigError(f"{where}: a last_seq outside 0..{MAX_CMD_SEQ}")
        return entries

    def commit(self, key_id: int, cmd_seq: int) -> None:
        """Save the window with ``cmd_seq`` accepted for ``key_id``; PacketError (state_not_saved) if not."""
        entries = {**self.entries, key_id: {"fingerprint": self.prints[key_id], "last_seq": cmd_seq}}
        text = json.dumps({"version": 1, "keys": {str(k): v for k, v in sorted(entries.items())}},
                          indent=1) + "\n"
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            write_atomic(self.path, lambda f: f.write(text.encode("ascii")))
            _fsync_dir(self.path.parent)
        except OSError as exc:
            raise PacketError(f"command window not saved to {self.path}: {exc.strerror or exc}", b"",
                              "state_not_saved") from None
        self.entries = entries
        self.saves += 1


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
