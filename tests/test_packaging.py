"""setup.cfg ships every data file: its folder is a package it finds, and a package_data glob takes it."""

from __future__ import annotations

import configparser
import fnmatch
import subprocess
from pathlib import Path

from setuptools import find_namespace_packages, find_packages

ROOT = Path(__file__).resolve().parent.parent
CODE_SUFFIXES = {".py", ".pyc"}


def _options() -> tuple[list[str], dict[str, list[str]]]:
    """The packages setup.cfg's find: or find_namespace: finds, and its package_data globs by package."""
    cfg = configparser.ConfigParser()
    cfg.read(ROOT / "setup.cfg", encoding="utf-8")
    finders = {"find:": find_packages, "find_namespace:": find_namespace_packages}
    finder = finders[cfg["options"]["packages"].strip()]
    find = cfg["options.packages.find"]
    include = find["include"].split()
    exclude = find.get("exclude", "").split()
    packages = finder(where=str(ROOT), include=include, exclude=exclude)
    data = {pkg: [g.strip() for g in globs.replace("\n", ",").split(",") if g.strip()]
            for pkg, globs in cfg["options.package_data"].items()}
    return packages, data


def _data_files(packages: list[str]) -> list[Path]:
    """The tracked files in the shipped folders that are not code (the whole tree where git is absent)."""
    roots = sorted({p.split(".")[0] for p in packages})
    try:
        out = subprocess.run(["git", "ls-files", "--", *roots], cwd=ROOT, capture_output=True, text=True,
                             check=True, timeout=30).stdout
        files = [ROOT / line for line in out.splitlines() if line]
    except (OSError, subprocess.SubprocessError):
        files = [f for r in roots for f in (ROOT / r).rglob("*") if f.is_file()]
    return sorted(f for f in files if f.suffix not in CODE_SUFFIXES and "__pycache__" not in f.parts)


def test_every_data_file_is_package_data_of_its_folder():
    packages, data = _options()
    files = _data_files(packages)
    assert any(f.suffix == ".toml" for f in files) and any(f.suffix == ".dbc" for f in files)
    missed = []
    for f in files:
        parts = f.parent.relative_to(ROOT).parts
        pkg = ".".join(parts)
        owners = {".".join(parts[:n]): "/".join((*parts[n:], f.name)) for n in range(1, len(parts) + 1)}
        taken = any(fnmatch.fnmatch(rel, g) for owner, rel in owners.items() for g in data.get(owner, []))
        if pkg not in packages or not taken:
            missed.append(f"{f.relative_to(ROOT)} (package {pkg!r} found: {pkg in packages}; "
                          f"taken by a package_data glob: {taken})")
    why = "not package data of a package that setup.cfg finds (setuptools: 'Package would be ignored')"
    assert not missed, why + ":\n" + "\n".join(missed)


def test_package_data_names_only_found_packages_and_no_cache_folder():
    packages, data = _options()
    assert not [p for p in packages if p.endswith("__pycache__")]
    assert set(data) <= set(packages), sorted(set(data) - set(packages))
