"""Compare two commits' behaviour: every library scenario in direct mode, fixed seeds.

Each commit is checked out in a temporary git worktree and every runnable library scenario is run
there with ``rover-bench run NAME --mode direct --seed S`` (the worktree's own code first on the
path). The verdicts, each criterion's verdict and every numeric metric are compared to a number of
significant digits (3 by default). Prints one JSON object; exit 0 when the two agree, 1 when not.

    python tools/compare_behaviour.py BASE [HEAD] [--scenarios a,b] [--seeds 1,2] [--digits 3] [--jobs 2]

HEAD defaults to the working tree (uncommitted changes included).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
WORKTREE = "WORKTREE"
WALL_CLOCK = frozenset({"wall_s", "real_time_factor"})
"""Metrics of the host's wall clock, different on every run: not behaviour."""


def _git(*args: str, cwd: Path = REPO) -> str:
    return subprocess.run(["git", *args], cwd=cwd, check=True, capture_output=True, text=True).stdout


def checkout(commit: str, into: Path) -> Path:
    """A tree of ``commit`` (or the working tree itself for WORKTREE) to run from."""
    if commit == WORKTREE:
        return REPO
    _git("worktree", "add", "--detach", str(into), commit)
    return into


def remove_checkout(commit: str, path: Path) -> None:
    """Remove a worktree made by ``checkout``."""
    if commit != WORKTREE:
        _git("worktree", "remove", "--force", str(path))


def library_names(tree: Path) -> list[str]:
    """Runnable library scenarios of a tree (as its own ``rover-bench list`` prints them)."""
    out = _run_cli(tree, ["list"], check=True).stdout
    return [line.split()[0] for line in out.splitlines() if line.strip()]


def _run_cli(tree: Path, args: list[str], check: bool = False) -> subprocess.CompletedProcess[str]:
    code = "import sys; from scenarios.cli.main import main; sys.exit(main())"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=tree, capture_output=True,
                          text=True, check=check)


def run_one(tree: Path, name: str, seed: int | None, out: Path) -> dict:
    """Run one scenario in direct mode; its result.json (or the failure to run)."""
    seed_args = [] if seed is None else ["--seed", str(seed)]
    proc = _run_cli(tree, ["run", name, "--mode", "direct", *seed_args, "--out", str(out)])
    result = out / "result.json"
    if not result.exists():
        return {"error": f"exit {proc.returncode}: {proc.stderr.strip()[-400:]}"}
    return json.loads(result.read_text())


def significant(value: float, digits: int) -> str:
    """``value`` rounded to ``digits`` significant digits, as text (NaN and inf as themselves)."""
    if not math.isfinite(value):
        return repr(value)
    return f"{value:.{digits}g}" if value != 0 else "0"


def differences(before: dict, after: dict, digits: int) -> list[str]:
    """What differs between two results: verdicts, criteria verdicts, metrics to ``digits``."""
    if before.get("error") or after.get("error"):  # result.json always has the key: null when the run went
        return [] if before.get("error") == after.get("error") else [
            f"error: {before.get('error')!r} -> {after.get('error')!r}"]
    found = []
    if before.get("passed") != after.get("passed"):
        found.append(f"passed: {before.get('passed')} -> {after.get('passed')}")
    old, new = _criteria(before), _criteria(after)
    found += [f"criterion {k}: {old.get(k)} -> {new.get(k)}" for k in sorted(old.keys() | new.keys())
              if old.get(k) != new.get(k)]
    m_old, m_new = before.get("metrics", {}), after.get("metrics", {})
    for key in sorted((m_old.keys() | m_new.keys()) - WALL_CLOCK):
        a, b = _shown(m_old.get(key), digits), _shown(m_new.get(key), digits)
        if a != b:
            found.append(f"metric {key}: {a} -> {b}")
    return found


def _criteria(result: dict) -> dict[str, object]:
    """Each criterion's verdict by its metric (or text); a metric judged twice is told apart by its count."""
    verdicts: dict[str, object] = {}
    for c in result.get("criteria", []):
        key = base = c.get("metric") or c["text"]
        n = 1
        while key in verdicts:
            n += 1
            key = f"{base} #{n}"
        verdicts[key] = c["passed"]
    return verdicts


def _shown(value: object, digits: int) -> str:
    """A metric as compared: a number to ``digits`` significant digits, anything else as its repr."""
    if value is None:
        return "missing"
    if isinstance(value, bool | int | float) and not isinstance(value, bool):
        return significant(float(value), digits)
    return repr(value)


def _parse() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("base", help="commit to compare from")
    p.add_argument("head", nargs="?", default=WORKTREE, help="commit to compare to (default: working tree)")
    p.add_argument("--scenarios", default="", help="comma-separated names (default: every library scenario)")
    p.add_argument("--seeds", default="", help="comma-separated seeds (default: each scenario's own)")
    p.add_argument("--digits", type=int, default=3, help="significant digits compared (default: 3)")
    p.add_argument("--jobs", type=int, default=2, help="runs at a time (default: 2)")
    return p.parse_args()


def main() -> int:
    """Run both commits' library and print the comparison as JSON."""
    args = _parse()
    seeds: list[int | None] = [int(s) for s in args.seeds.split(",") if s] or [None]
    with tempfile.TemporaryDirectory(prefix="compare-") as tmp:
        root = Path(tmp)
        trees = {c: checkout(c, root / f"tree{i}") for i, c in enumerate((args.base, args.head))}
        try:
            names = ([n for n in args.scenarios.split(",") if n] or
                     sorted(set(library_names(trees[args.base])) & set(library_names(trees[args.head]))))
            jobs = [(c, n, s) for n in names for s in seeds for c in trees]
            with ThreadPoolExecutor(args.jobs) as pool:
                results = list(pool.map(lambda j: run_one(trees[j[0]], j[1], j[2],
                                                          root / "out" / f"{j[0][:12]}-{j[1]}-{j[2]}"), jobs))
        finally:
            for c, path in trees.items():
                remove_checkout(c, path)
    by_job = dict(zip(jobs, results, strict=True))
    runs = []
    for n in names:
        for s in seeds:
            before, after = by_job[(args.base, n, s)], by_job[(args.head, n, s)]
            runs.append({"scenario": n, "seed": s, "passed_before": before.get("passed"),
                         "passed_after": after.get("passed"), "metrics": len(after.get("metrics", {})),
                         "differences": differences(before, after, args.digits)})
    same = all(not r["differences"] for r in runs)
    print(json.dumps({"base": args.base, "head": args.head, "digits": args.digits, "same": same,
                      "runs": runs}, indent=1))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
