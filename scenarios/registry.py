"""Registries by name: library scenarios (package data), runners by mode, reproductions; imported lazily.

A registry entry is ``"module:attribute"`` (imported on first use) or a callable (handy in tests); a runner
is registered as a ``Runner``, which declares the options it takes (the runners' contract).
An unknown name raises ConfigError listing the valid ones.
"""

from __future__ import annotations

import importlib
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from scenarios.format.schema import Scenario

from estimator.errors import ConfigError
from estimator.validation import loads_toml, show

RunFunction = Callable[..., Mapping[str, Any]]
"""``run(scenario, out_dir, *, speed=1.0, **declared_options) -> {"metrics": ..., "outputs": ...}``."""


@dataclass(frozen=True)
class Runner:
    """The runners' contract: a run function and the options it takes beyond scenario, out_dir and speed.

    ``rover-bench run`` passes a runner exactly the options it declares here; a bare function registered
    instead (a user's runner, a test's fake) takes none.
    """

    run: RunFunction
    link: bool = False
    """Takes ``link=``: the run's recorder (scenarios.runners.link.RunLink)."""
    telemetry_to: bool = False
    """Takes ``telemetry_to=``: 'host:port' destinations of an in-process onboard's telemetry."""
    attitude: bool = False
    """Takes ``attitude=``: how the onboard reads the AMU ("can" or "serial")."""

    def __call__(self, scenario: Scenario, out_dir: Path, *, speed: float = 1.0,
                 **options: Any) -> Mapping[str, Any]:
        """Call the runner."""
        return self.run(scenario, out_dir, speed=speed, **options)

    @property
    def options(self) -> tuple[str, ...]:
        """Names of the keyword options it takes (beyond ``speed``)."""
        return tuple(name for name in ("link", "telemetry_to", "attitude") if getattr(self, name))


def as_runner(entry: Runner | RunFunction) -> Runner:
    """A registry entry as a Runner: a bare function takes no option."""
    return entry if isinstance(entry, Runner) else Runner(entry)


RUNNERS: dict[str, str | Callable[..., Any]] = {
    "direct": "scenarios.runners.direct:RUNNER",
    "hil": "scenarios.runners.hil:RUNNER",
}
"""Runner by scenario mode: a scenarios.runners.contract.Runner (the options it takes declared), or a bare
``run(scenario, out_dir, *, speed=1.0) -> {"metrics": ..., "outputs": ...}`` that takes none."""

REPRODUCTIONS: dict[str, str | Callable[..., dict]] = {
    "table3": "scenarios.reproduce.compensation.table3:main",
    "fig9": "scenarios.reproduce.compensation.fig9:main",
    "fig5": "scenarios.reproduce.compensation.fig5:main",
    "table5": "scenarios.reproduce.table5:main",
    "fig16": "scenarios.reproduce.fig16:main",
    "fig13": "scenarios.reproduce.fig13:main",
    "fig15": "scenarios.reproduce.fig15:main",
    "refine": "scenarios.reproduce.compensation.refine:main",
}
"""Reproduction of a result of the paper, by name: ``main(args) -> dict``."""


def library_dir() -> Traversable:
    """The folder of library scenario files (package data: the namespace package ``scenarios.library``)."""
    return resources.files("scenarios") / "library"


def library_files() -> dict[str, Traversable]:
    """Every file of the library by name, the bases included (what ``extends`` may name)."""
    files = [f for f in library_dir().iterdir() if f.name.endswith(".toml")]
    return {f.name[: -len(".toml")]: f for f in sorted(files, key=lambda f: f.name)}


def _document(file: Traversable) -> dict[str, Any]:
    """The TOML document of a library file; TOMLDecodeError, OSError or UnicodeDecodeError if unreadable."""
    return loads_toml(file.read_text(encoding="utf-8"))


def is_base(file: Traversable) -> bool:
    """True for a base file (top-level ``base = true``): scenarios extend it; it is not run (an unreadable
    file counts as a scenario, so that loading it reports why)."""
    try:
        return _document(file).get("base") is True
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
        return False


def _library_files() -> dict[str, Traversable]:
    return {name: f for name, f in library_files().items() if not is_base(f)}


def scenario_names() -> list[str]:
    """Names of the library scenarios, sorted (the bases they extend left out)."""
    return list(_library_files())


def base_names() -> list[str]:
    """Names of the library's base files, sorted."""
    return [name for name, f in library_files().items() if is_base(f)]


def extending(base: str) -> list[str]:
    """Names of the library scenarios whose file says ``extends = base``, sorted."""
    out = []
    for name, file in _library_files().items():
        try:
            if _document(file).get("extends") == base:
                out.append(name)
        except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError):
            continue
    return out


def list_scenarios() -> dict[str, str]:
    """Library scenarios: name -> the description their own file gives (or why it cannot be read); bases
    left out."""
    out: dict[str, str] = {}
    for name, file in _library_files().items():
        try:
            table = _document(file).get("scenario", {})
            out[name] = str(table.get("description", "")) if isinstance(table, dict) else ""
        except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError) as exc:
            out[name] = f"(unreadable: {exc})"
    return out


def is_path(name_or_path: str | Path) -> bool:
    """True when the argument names a file rather than a library scenario."""
    text = str(name_or_path)
    return isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text or "\\" in text


def find_scenario(name_or_path: str | Path) -> Traversable | Path:
    """The file of a library scenario name or a path to a .toml file; ConfigError if neither."""
    if is_path(name_or_path):
        path = Path(name_or_path)
        try:
            found = path.is_file()
        except OSError as exc:  # a name the file system refuses (too long)
            raise ConfigError(f"{show(str(path))}: scenario file not found ({exc.strerror})") from None
        if not found:
            raise ConfigError(f"{path}: scenario file not found")
        return path
    files = library_files()
    if name_or_path not in files:
        known = ", ".join(_library_files()) or "none"
        raise ConfigError(f"unknown scenario {name_or_path!r}; known scenarios: {known} "
                          "(or give a path to a .toml file)")
    return files[str(name_or_path)]


def resolve(registry: Mapping[str, str | Callable[..., Any]], name: str, what: str) -> Callable[..., Any]:
    """The callable registered under ``name`` (imported lazily); ConfigError listing the known names."""
    if name not in registry:
        raise ConfigError(f"unknown {what} {name!r}; known: {', '.join(sorted(registry))}")
    entry = registry[name]
    if callable(entry):
        return entry
    module_name, _, attribute = entry.partition(":")
    module = importlib.import_module(module_name)
    try:
        return getattr(module, attribute)
    except AttributeError:
        raise ConfigError(f"{what} {name!r}: {module_name} has no {attribute!r} ({entry})") from None


def get_runner(mode: str) -> Runner:
    """The runner for a scenario mode, with the options it takes."""
    return as_runner(resolve(RUNNERS, mode, "runner mode"))


def get_reproduction(name: str) -> Callable[..., dict]:
    """The reproduction registered under a name."""
    return resolve(REPRODUCTIONS, name, "reproduction")
