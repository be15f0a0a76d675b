"""The README and the documentation site say only what exists.

The site builds in strict mode without a warning; the README stays short and links every page; every
``make`` target, every ``rover-bench`` subcommand and option, every ``rover-onboard`` and ``rover-gse``
option, every repository path and every module named in the README, the pages and the changelog exists.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import os
import re
import shlex
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
README = ROOT / "README.md"
MAKEFILE = ROOT / "Makefile"
BIN = Path(sys.executable).parent
"""The venv's bin folder: its console scripts are the ones the README tells the user to run."""
README_MAX_LINES = 250
SCRIPTS = ("rover-bench", "rover-onboard", "rover-gse")
PACKAGES = ("estimator", "firmware_sim", "bench", "scenarios", "gse")
FOLDERS = (*PACKAGES, "tests", "benchmarks", "docs", "tools")
"""Top-level folders: a token that starts with one of them and a slash names a repository path."""
PAGES_NOT_LINKED = ("index.md", "changelog.md")
"""Pages the README need not link (the site's home; the changelog, linked as CHANGELOG.md)."""

_FENCE = re.compile(r"^```[^\n]*\n(.*?)^```", re.M | re.S)
_SPAN = re.compile(r"`([^`]+)`")
_MAKE = re.compile(r"\bmake\s+([a-z][\w-]*)")
_OPTION = re.compile(r"(?<![\w-])(--[a-z][a-z0-9-]*)")
_LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)[^)]*\)")
_PREFIXES = re.compile(r"^(?:\$\s+)?(?:[A-Z_]+=\S+\s+)*(?:nice\s+-n\s+\d+\s+)?(?:\.venv/bin/)?")


def _documents() -> list[Path]:
    """The README, the changelog and every page of the site."""
    return [README, ROOT / "CHANGELOG.md", *sorted(DOCS.rglob("*.md"))]


def _code(text: str) -> tuple[list[str], list[str]]:
    """The lines of the fenced code blocks, and the inline code spans of the rest."""
    lines = [line for block in _FENCE.findall(text) for line in block.splitlines()]
    prose = _FENCE.sub("", text)
    return lines, [span.replace("\n", " ") for span in _SPAN.findall(prose)]


def _all_code() -> list[tuple[str, str]]:
    """Every code line and span with the document it is in."""
    found = []
    for path in _documents():
        lines, spans = _code(path.read_text(encoding="utf-8"))
        found += [(path.relative_to(ROOT).as_posix(), piece) for piece in (*lines, *spans)]
    return found


def _command(piece: str) -> list[str] | None:
    """The words of a command line that runs one of the console scripts (comments dropped), else None."""
    try:
        words = shlex.split(_PREFIXES.sub("", piece.strip()), comments=True)
    except ValueError:
        return None
    return words if words and words[0] in SCRIPTS else None


@functools.cache
def _help(script: str, sub: str = "") -> tuple[int, str]:
    """Exit code and text of ``script [sub] --help``, run as the user would (the venv's console script)."""
    argv = [str(BIN / script), *([sub] if sub else []), "--help"]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120, cwd=ROOT,
                          env={**os.environ, "QT_QPA_PLATFORM": "offscreen"})
    return done.returncode, done.stdout + done.stderr


def _subcommand(words: list[str]) -> str:
    """The subcommand of a rover-bench line ('' for the other scripts, or none given)."""
    if words[0] != "rover-bench":
        return ""
    return next((w for w in words[1:] if not w.startswith("-")), "")


@functools.cache
def _library() -> frozenset[str]:
    """The library scenarios (what ``rover-bench list`` prints)."""
    from scenarios.registry import list_scenarios

    return frozenset(list_scenarios())


def _is_placeholder(word: str) -> bool:
    """NAME, FILE, HOST:PORT and the like; or a file path, which the path check judges."""
    return word.upper() == word or "/" in word or word.endswith(".toml") or word == "..."


def _argument_problems(words: list[str], sub: str) -> list[str]:
    """A library scenario, suite or reproduction named on the line that does not exist."""
    from scenarios.registry import REPRODUCTIONS
    from scenarios.suite.spec import suite_names

    rest = [w.strip("[]") for w in words[words.index(sub) + 1:]] if sub else []  # [--opt X]: optional
    takes_value = set(re.findall(r"(--[\w-]+)[ =](?:[A-Z_]+|\{)", _help(words[0], sub)[1]))
    positional, values = [], {}
    for before, word in zip(["", *rest], rest, strict=False):
        if word.startswith("-"):
            continue
        if before in takes_value:
            values[before] = word
        else:
            positional.append(word)
    named: list[tuple[str, frozenset[str]]] = []
    if sub in ("run", "check"):
        named = [(word, _library()) for word in positional]
    elif sub == "reproduce" and positional:
        named = [(positional[0], frozenset(REPRODUCTIONS))]
    if "--scenario" in values:
        named.append((values["--scenario"], _library()))
    if "--suite" in values:
        named.append((values["--suite"], frozenset(suite_names())))
    return [f"{word!r} is not one of {sorted(known)}" for word, known in named
            if not _is_placeholder(word) and word not in known]


def _doc_path_tokens(piece: str) -> list[str]:
    """The words of a code piece that name a repository path."""
    words = re.split(r"[\s\"'(),;=]+", piece)
    tokens = [w.rstrip(".:,") for w in words]
    return [t for t in tokens if t.split("/", 1)[0] in FOLDERS and "/" in t]


def _path_problem(token: str) -> str | None:
    """Why a path named in the docs does not exist (a ``file.py::test`` needs that test), else None."""
    path, _, test = token.partition("::")
    if any(c in path for c in "<>{}|") or "..." in path:
        return None
    matches = list(ROOT.glob(path)) if "*" in path else [ROOT / path]
    if not any(m.exists() for m in matches):
        return f"{token}: no such file or folder"
    if test and not re.search(rf"^\s*def {re.escape(test)}\b", matches[0].read_text(encoding="utf-8"), re.M):
        return f"{token}: {path} has no test {test}"
    return None


def _module_problem(token: str) -> str | None:
    """Why a dotted name of the project's (a module, or an attribute of one) does not resolve, else None."""
    parts = token.split(".")
    for cut in range(len(parts), 1, -1):
        name = ".".join(parts[:cut])
        try:
            spec = importlib.util.find_spec(name)
        except ModuleNotFoundError:
            spec = None
        if spec is None:
            continue
        target: object = importlib.import_module(name)
        for attr in parts[cut:]:
            if not hasattr(target, attr):
                return f"{token}: {name} has no {'.'.join(parts[cut:])}"
            target = getattr(target, attr)
        return None
    return f"{token}: no such module"


def _module_tokens(piece: str) -> list[str]:
    """The words of a code piece that are dotted names inside the project's packages."""
    words = re.split(r"[\s\"'(),;=]+", piece)
    pattern = re.compile(rf"^(?:{'|'.join(PACKAGES)})(?:\.[A-Za-z_]\w*)+$")
    names = [w.rstrip(".:,") for w in words if pattern.match(w.rstrip(".:,"))]
    return [n for n in names if not any(part.isupper() for part in n.split("."))]  # NAME: a placeholder


def test_the_site_builds_in_strict_mode_without_a_warning(tmp_path: Path) -> None:
    """``mkdocs build --strict``, as ``make docs`` runs it: no broken link, anchor or reference."""
    missing = [m for m in ("mkdocs", "material", "mkdocstrings", "mkdocstrings_handlers.python")
               if importlib.util.find_spec(m.split(".")[0]) is None]
    if missing:
        pytest.skip(f"the docs extra is not installed (no {', '.join(missing)}): pip install -e '.[docs]'")
    done = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    warnings = [line for line in done.stderr.splitlines() if "WARNING" in line or "ERROR" in line]
    assert done.returncode == 0 and not warnings, done.stderr[-4000:]
    assert (tmp_path / "site" / "index.html").is_file()


def test_the_readme_is_short() -> None:
    """The README is an overview; the reference lives in the pages."""
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines (at most {README_MAX_LINES})"


def test_every_make_target_named_exists() -> None:
    """``make X`` in a code block or span of the README or the pages is a target of the Makefile."""
    targets = set(re.findall(r"^([A-Za-z0-9_.-]+)\s*:(?!=)", MAKEFILE.read_text(encoding="utf-8"), re.M))
    named = {(doc, target) for doc, piece in _all_code() for target in _MAKE.findall(piece)}
    missing = sorted(f"{doc}: make {target}" for doc, target in named if target not in targets)
    assert not missing, f"no such Makefile target: {missing}"


def test_every_command_line_names_real_subcommands_and_options() -> None:
    """Each rover-bench, rover-onboard and rover-gse line shown names a real subcommand, options and names."""
    commands = [(doc, words) for doc, piece in _all_code() if (words := _command(piece)) is not None]
    assert commands, "no command line found in the README or the pages"
    wanted = sorted({(words[0], _subcommand(words)) for _, words in commands})
    absent = [script for script in SCRIPTS if not (BIN / script).is_file()]
    assert not absent, f"console scripts not installed in {BIN}: {absent} (pip install -e .)"
    with ThreadPoolExecutor(max_workers=4) as pool:
        list(pool.map(lambda key: _help(*key), wanted))
    problems = []
    for doc, words in commands:
        sub = _subcommand(words)
        code, text = _help(words[0], sub)
        line = " ".join(words)
        if code != 0:
            problems.append(f"{doc}: {line}: '{words[0]} {sub} --help' exits {code}")
            continue
        known = set(_OPTION.findall(text))
        problems += [f"{doc}: {line}: no option {opt}" for opt in _OPTION.findall(line) if opt not in known]
        problems += [f"{doc}: {line}: {p}" for p in _argument_problems(words, sub)]
    assert not problems, "\n".join(problems)


def test_every_repository_path_and_module_named_exists() -> None:
    """Paths (``estimator/...``, ``tests/...py::test_x``) and dotted names in code exist in the tree."""
    problems = set()
    for doc, piece in _all_code():
        problems |= {f"{doc}: {p}" for t in _doc_path_tokens(piece) if (p := _path_problem(t))}
        problems |= {f"{doc}: {p}" for t in _module_tokens(piece) if (p := _module_problem(t))}
    assert not problems, "\n".join(sorted(problems))


def test_every_relative_link_of_the_readme_resolves() -> None:
    """Links and images of the README that are not URLs point at files of the repository."""
    links = _LINK.findall(README.read_text(encoding="utf-8"))
    relative = [link for link in links if not re.match(r"^[a-z]+:|^#", link)]
    assert relative, "the README links no page"
    missing = [link for link in relative if not (ROOT / link.split("#", 1)[0]).exists()]
    assert not missing, f"README links to missing files: {missing}"


def test_the_readme_links_every_page() -> None:
    """A newcomer finds the page of any subsystem from the README in one click."""
    linked = {(ROOT / link.split("#", 1)[0]).resolve() for link in _LINK.findall(README.read_text("utf-8"))}
    pages = [p for p in sorted(DOCS.rglob("*.md")) if p.relative_to(DOCS).as_posix() not in PAGES_NOT_LINKED]
    unlinked = [p.relative_to(ROOT).as_posix() for p in pages if p.resolve() not in linked]
    assert not unlinked, f"pages the README does not link: {unlinked}"
