"""A user's own scenario file, as the format lets one write it: a library scenario it extends, and the
keys it changes in their tables (values as TOML text)."""

from __future__ import annotations

from pathlib import Path

TABLES = {"name": "scenario", "seed": "scenario", "duration_s": "scenario", "speed_m_s": "rover",
          "stops": "rover", "profile": "slip"}
"""The table of each key the tests change."""


def user_scenario(path: Path, extends: str, **values: str) -> Path:
    """Write ``extends = "EXTENDS"`` and ``values`` (each under its table of TABLES) to path; returns it."""
    tables: dict[str, list[str]] = {}
    for key, value in values.items():
        tables.setdefault(TABLES[key], []).append(f"{key} = {value}")
    text = f'extends = "{extends}"\n' + "".join(f"\n[{name}]\n" + "\n".join(lines) + "\n"
                                               for name, lines in tables.items())
    path.write_text(text, encoding="utf-8")
    return path
