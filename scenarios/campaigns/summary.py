"""A campaign's summary: per value of each parameter (and over all runs) the pass rates and metric spreads.

One row per (parameter, value): ``runs``, ``errors``, ``pass_rate`` (an error row counts as not
passed), ``pass_rate.METRIC`` per criterion, and per numeric metric its ``mean``, ``std``, ``p5``,
``p50``, ``p95`` over the finite values and ``finite`` (how many were finite: a delay is inf when the
alarm never came). Random parameters that are numbers are binned into equal-width bins. With two or
more axes, ``parameter = "combination"`` gives the same per combination of their values.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from scenarios.campaigns.execute import TIMING_COLUMNS

PERCENTILES = (5, 50, 95)
NOT_METRICS = {"run", "seed", "passed", *TIMING_COLUMNS}


def metric_columns(table: pd.DataFrame, axes: list[str]) -> list[str]:
    """The numeric metric columns of a results table."""
    out = []
    for c in table.columns:
        if c in NOT_METRICS or c in axes or c.startswith("ok."):
            continue
        if pd.api.types.is_numeric_dtype(table[c]) and not pd.api.types.is_bool_dtype(table[c]):
            out.append(c)
    return out


def _stats(values: pd.Series) -> dict[str, float]:
    v = values.to_numpy(dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return {"mean": np.nan, "std": np.nan, **{f"p{p}": np.nan for p in PERCENTILES}, "finite": 0}
    pct = np.percentile(v, PERCENTILES)
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            **{f"p{p}": float(x) for p, x in zip(PERCENTILES, pct, strict=True)}, "finite": int(v.size)}


def _group_row(parameter: str, value: object, rows: pd.DataFrame, metrics: list[str]) -> dict:
    out: dict[str, object] = {"parameter": parameter, "value": str(value), "runs": len(rows),
                              "errors": int((rows["status"] == "error").sum())}
    out["pass_rate"] = float(rows["passed"].fillna(False).astype(bool).mean())
    for c in rows.columns:
        if c.startswith("ok."):
            out[f"pass_rate.{c[3:]}"] = float(rows[c].fillna(False).astype(bool).mean())
    for m in metrics:
        out.update({f"{m}.{k}": v for k, v in _stats(rows[m]).items()})
    return out


def grouping(table: pd.DataFrame, name: str, binned: bool, bins: int) -> pd.Series:
    """The value each run has on an axis, as text (a random number binned into ``bins`` equal bins)."""
    column = table[name]
    if binned and pd.api.types.is_numeric_dtype(column) and column.nunique() > bins:
        return pd.cut(column, bins=bins).astype(str)
    return column.astype(str)


def summarise(table: pd.DataFrame, axes: list[str], random_axes: tuple[str, ...] = (),
              bins: int = 5) -> pd.DataFrame:
    """The summary table of a results table (one row per parameter value, and one for all runs)."""
    if table.empty:
        return pd.DataFrame(columns=["parameter", "value", "runs", "errors", "pass_rate"])
    metrics = metric_columns(table, axes)
    rows = [_group_row("all", "all", table, metrics)]
    for name in axes:
        keys = grouping(table, name, name in random_axes, bins)
        for value in pd.unique(keys):
            rows.append(_group_row(name, value, table[keys == value], metrics))
    if len(axes) > 1:
        combo = pd.Series([" | ".join(map(str, r)) for r in table[axes].itertuples(index=False)],
                          index=table.index)
        for value in pd.unique(combo):
            rows.append(_group_row("combination", value, table[combo == value], metrics))
    return pd.DataFrame(rows)


def pass_table(summary: pd.DataFrame) -> str:
    """A plain-text table of the pass rates per parameter value (what the command prints)."""
    rates = [c for c in summary.columns if c.startswith("pass_rate")]
    show = summary[["parameter", "value", "runs", "errors", *rates]].copy()
    show.columns = [c.replace("pass_rate.", "") if c != "pass_rate" else "all criteria" for c in show.columns]
    for c in show.columns[4:]:
        show[c] = (100 * show[c]).map(lambda x: f"{x:.0f}%")
    return show.to_string(index=False)
