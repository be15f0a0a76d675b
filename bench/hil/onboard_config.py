"""The onboard config the bench writes for a HIL run: a TOML document of flat tables for the bench's ports."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from estimator.errors import ConfigError
from estimator.protocols.amu import ASSUMPTIONS

TEXT_BAUD = ASSUMPTIONS["text_baud"].integer()
"""The AMU text port's baud rate (the emulator's)."""
POLL_S = 0.002
"""The onboard's longest wait for a CAN frame per pass (a shorter wait reads the next scan sooner)."""
LRF_TIMEOUT_S = 3.0
"""Wall seconds without a scan before the onboard reopens the LRF (longer than a loaded machine's stall)."""
SILENCE_S = 10.0
"""Wall seconds of CAN (or AMU text) silence before the onboard gives up: a loaded CI machine may stall
the bench for a second or two, which must not end a run; a dead bench still ends it."""


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items() if v is not None) + "}"
    raise ConfigError(f"cannot write {value!r} to TOML")


def to_toml(tables: Mapping[str, Mapping[str, Any]]) -> str:
    """A TOML document of flat tables (the onboard config the bench generates). A key whose value is None
    is left out: TOML has no null, and the onboard reads a missing key as its default (an optional's None)."""
    lines = []
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{key} = {_toml_value(value)}" for key, value in table.items() if value is not None]
        lines.append("")
    return "\n".join(lines)


def onboard_tables(endpoints: Mapping[str, str], out_dir: Path, *, wheels: tuple[str, ...],
                   plan: Mapping[str, Any], estimator: Mapping[str, Any], lrf: str = "lrf_tcp",
                   attitude: str = "can", extra: Mapping[str, Mapping[str, Any]] | None = None) -> dict:
    """The onboard config's tables for the bench's ports (LRF on TCP or pty, CAN on the SLCAN pty).

    ``attitude``: "can" (the AMU's frames through the SLCAN adapter) or "serial" (its text line on the
    ``amu_pty`` endpoint). ``extra``: further tables as they are (the onboard's [slip] and [alarm]).
    """
    if attitude not in ("can", "serial"):
        raise ConfigError(f"onboard_tables attitude={attitude!r}: allowed 'can', 'serial'")
    tables: dict = {
        "lrf": {"url": endpoints[lrf], "timeout_s": LRF_TIMEOUT_S},
        "can": {"interface": "slcan", "channel": endpoints["can_pty"], "bitrate": 1_000_000,
                "wheels": list(wheels), "silence_s": SILENCE_S, "extra": {"sleep_after_open": 0.0}},
    }
    if attitude == "serial":
        tables["attitude"] = {"interface": "serial", "url": endpoints["amu_pty"], "baudrate": TEXT_BAUD,
                              "silence_s": SILENCE_S}
    tables.update({
        "plan": dict(plan),
        "estimator": dict(estimator),
        "output": {"dir": str(out_dir)},
        "onboard": {"poll_s": POLL_S},
        **{name: dict(table) for name, table in (extra or {}).items()},
    })
    return tables
