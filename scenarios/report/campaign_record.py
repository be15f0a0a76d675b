"""``campaign.json``: what made a campaign's table, beside it. The campaign file (its text and sha256), its
axes and criteria, and one session per ``rover-bench campaign`` call that ran or tabulated it (the
project's version and commit, Python and the key libraries, the host, the cluster, the runs it ran, its
wall time): a campaign resumed on another commit keeps both sessions.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from scenarios.campaigns.plan import axis_names
from scenarios.campaigns.spec import Campaign
from scenarios.suite.provenance import Start, software, source_version

RECORD = "campaign.json"
MAX_SESSIONS = 100
"""Sessions kept in campaign.json (the latest)."""


def _file(source: str) -> dict[str, Any]:
    try:
        raw = Path(source).read_bytes()
    except OSError as exc:
        return {"path": source, "error": str(exc)}
    return {"path": source, "sha256": hashlib.sha256(raw).hexdigest(), "text": raw.decode("utf-8", "replace")}


def criteria_of(campaign: Campaign) -> list[dict[str, Any]]:
    """The criteria the runs are judged by (each distinct one once, over the base scenarios)."""
    out: list[dict[str, Any]] = []
    for base in campaign.bases.values():
        for c in base.get("criteria") or []:
            if isinstance(c, Mapping) and dict(c) not in out:
                out.append(dict(c))
    return out


def campaign_record(campaign: Campaign) -> dict[str, Any]:
    """The campaign as its file declares it."""
    return {"name": campaign.name, "description": campaign.description, "file": _file(campaign.source),
            "scenario": campaign.scenario, "measure": campaign.measure, "seeds": list(campaign.seeds),
            "samples": campaign.samples, "sample_seed": campaign.sample_seed,
            "require_pass_rate": campaign.require_pass_rate, "fixed": campaign.fixed,
            "axes": axis_names(campaign), "random_axes": [d.name for d in campaign.draws],
            "grid": {a.name: list(a.labels) for a in campaign.axes},
            "random": {d.name: {d.kind: list(d.args)} for d in campaign.draws},
            "criteria": criteria_of(campaign)}


def session_record(start: Start, outcome: Any, *, workers: int | None, scheduler: str | None,
                   only: Mapping[str, list[str]] | None) -> dict[str, Any]:
    """One call of the command: its project, software, host, cluster, what it ran and its wall time."""
    return {"project": source_version(), "software": software(), "host": start.host(),
            "cluster": ({"scheduler": scheduler} if scheduler
                        else {"local_workers": workers or "one per core"}),
            "only": dict(only or {}), "planned": outcome.planned, "stored_before": outcome.stored_before,
            "ran": outcome.ran, "wall_s": round(time.monotonic() - start.monotonic, 3)}


def read_record(out_dir: Path) -> dict[str, Any]:
    """campaign.json of a campaign folder ({} when there is none or it does not parse)."""
    try:
        data = json.loads((Path(out_dir) / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def write_record(out_dir: Path, campaign: Campaign, session: Mapping[str, Any]) -> dict[str, Any]:
    """Write campaign.json with this session added to the earlier ones; returns the record."""
    sessions = [s for s in read_record(out_dir).get("sessions") or [] if isinstance(s, Mapping)]
    record = {"campaign": campaign_record(campaign), "sessions": [*sessions, dict(session)][-MAX_SESSIONS:]}
    path = Path(out_dir) / RECORD
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(record, indent=1, default=str) + "\n", encoding="utf-8")
    tmp.replace(path)
    return record
