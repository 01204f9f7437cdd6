"""Summaries of a sweep per planner: the console table, CSV and JSON.

One summary row per (mode, scenario, planner label, baseline): runs, successes, failures
(crashed or timed out), and medians of planning time, states expanded, path length and cost (the
paper's Table 1 and 2 columns), and in mission mode of time driven, regret (time driven over the
oracle's on the same world: the same scenario, planner label, seed and simulator), replans and
replanning time. Medians of time and expansions are over every run that planned; of length,
cost, time driven and regret over the successful runs.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections import defaultdict
from typing import Any, Iterable, Sequence

import numpy as np

from .._io import atomic_write
from .run import RunRecord

__all__ = ["regrets", "paired_comparison", "summarize", "format_table", "write_csv", "write_json", "SUMMARY_COLUMNS"]


def _world(rec: RunRecord) -> tuple[str, str, int, str]:
    k = rec.key
    return (k.scenario, k.label, k.seed, k.simulator)


def regrets(records: Iterable[RunRecord]) -> dict[str, float]:
    """Regret of each successful mission run: its time driven over the oracle's on the same world
    (scenario, planner label, seed, simulator), by key id; runs whose oracle did not reach the
    goal, or did not run, have none."""
    recs = [r for r in records if r.key.mode == "mission"]
    oracle = {_world(r): r.time_driven_s for r in recs if r.key.baseline == "oracle" and r.success}
    out: dict[str, float] = {}
    for r in recs:
        o = oracle.get(_world(r))
        if r.success and o is not None and o > 0:
            out[r.key.id] = r.time_driven_s / o
    return out


def paired_comparison(a: Sequence[float], b: Sequence[float], *, rng: np.random.Generator,
                      resamples: int = 2000, level: float = 0.9) -> dict[str, Any]:
    """Compare two methods' regrets on the same worlds, pair by pair.

    Medians of each method over a group hide that the worlds are shared: the paired differences
    ``a - b`` say how often, and by how much, ``a`` is better on the same world, which is what
    "no worse than" means on chaotic missions whose regret scatters by several percent.

    Parameters
    ----------
    a, b : sequence of float
        Regret of each method on the same worlds, in the same order (``inf`` where the goal was
        not reached: it loses to any finite regret and ties with ``inf``).
    rng : numpy.random.Generator
        Draws the bootstrap resamples.
    resamples : int
        Bootstrap resamples of the pairs.
    level : float
        Coverage of the percentile interval of the median difference.

    Returns
    -------
    dict
        ``n`` pairs; ``median_a`` and ``median_b``; ``diff_median`` (median of ``a - b``, inf and
        inf counted as 0) with its bootstrap interval ``diff_lo``, ``diff_hi``; ``wins`` (``a``
        lower), ``losses``, ``ties``; ``sign_p``, the two-sided sign test's p-value of wins against
        losses (1 when there are none).
    """
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if x.shape != y.shape or x.ndim != 1:
        raise ValueError(f"paired regrets must be two sequences of one length, got {x.shape} and {y.shape}")
    if np.isnan(x).any() or np.isnan(y).any():
        raise ValueError("paired regrets must not be NaN (inf marks a mission that did not reach the goal)")
    if not 0.0 < level < 1.0 or resamples < 1:
        raise ValueError(f"level must be in (0, 1) and resamples at least 1, got {level!r} and {resamples!r}")
    with np.errstate(invalid="ignore"):
        d = np.where(x == y, 0.0, x - y)  # inf - inf is a tie, not NaN
    wins, losses = int((d < 0).sum()), int((d > 0).sum())
    out: dict[str, Any] = {"n": int(d.size), "median_a": math.nan, "median_b": math.nan, "diff_median": math.nan,
                           "diff_lo": math.nan, "diff_hi": math.nan, "wins": wins, "losses": losses,
                           "ties": int(d.size) - wins - losses, "sign_p": 1.0}
    if not d.size:
        return out

    def median(v: np.ndarray, axis: int | None = None) -> Any:
        # the lower median where infinities take part (inf and -inf do not average), else numpy's
        if np.isfinite(v).all():
            return np.median(v, axis=axis)
        return np.quantile(v, 0.5, axis=axis, method="inverted_cdf")

    boot = median(d[rng.integers(0, d.size, size=(int(resamples), d.size))], axis=1)
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2], method="inverted_cdf")
    med = (float(median(x)), float(median(y)), float(median(d)))
    m, k = wins + losses, min(wins, losses)
    # exact two-sided binomial tail, in log space so that a thousand pairs do not overflow
    logp = [math.lgamma(m + 1) - math.lgamma(i + 1) - math.lgamma(m - i + 1) - m * math.log(2) for i in range(k + 1)]
    out.update(median_a=med[0], median_b=med[1], diff_median=med[2],
               diff_lo=float(lo), diff_hi=float(hi),
               sign_p=min(1.0, 2.0 * sum(math.exp(v) for v in logp)) if m else 1.0)
    return out


def _median(v: Sequence[float]) -> float:
    a = np.asarray([x for x in v if x is not None and math.isfinite(x)], dtype=float)
    return float(np.median(a)) if a.size else math.nan


SUMMARY_COLUMNS = ("mode", "scenario", "planner", "baseline", "runs", "success", "failures", "time_ms",
                   "expansions", "length_m", "cost", "time_driven_s", "regret", "replans", "replan_ms")


def summarize(records: Iterable[RunRecord]) -> list[dict[str, Any]]:
    """One summary row per (mode, scenario, planner label, baseline), in first-seen order.

    ``time_ms`` and ``replan_ms`` are milliseconds; ``success`` is the fraction of runs that
    succeeded; NaN where a column has no value.
    """
    recs = list(records)
    reg = regrets(recs)
    groups: dict[tuple[str, str, str, str], list[RunRecord]] = defaultdict(list)
    for r in recs:
        groups[(r.key.mode, r.key.scenario, r.key.label, r.key.baseline)].append(r)
    rows = []
    for (mode, scenario, label, baseline), rs in groups.items():
        ok = [r for r in rs if r.success]
        planned = [r for r in rs if r.status not in ("crashed", "timeout")]
        row: dict[str, Any] = {
            "mode": mode, "scenario": scenario, "planner": label, "baseline": baseline, "runs": len(rs),
            "success": len(ok) / len(rs), "failures": sum(r.status in ("crashed", "timeout") for r in rs),
            "time_ms": _median([r.time_s * 1e3 for r in planned]),
            "expansions": _median([float(r.expansions) for r in planned]),
            "length_m": _median([r.length_m for r in ok]), "cost": _median([r.cost for r in ok]),
            "time_driven_s": math.nan, "regret": math.nan, "replans": math.nan, "replan_ms": math.nan,
        }
        if mode == "mission":
            row.update(time_driven_s=_median([r.time_driven_s for r in ok]),
                       regret=_median([reg[r.key.id] for r in ok if r.key.id in reg]),
                       replans=_median([float(r.replans) for r in planned]),
                       replan_ms=_median([r.replan_median_s * 1e3 for r in planned]))
        rows.append(row)
    return rows


def _fmt(v: Any, col: str) -> str:
    if isinstance(v, float):
        if not math.isfinite(v):
            return "-"
        if col == "success":
            return f"{100 * v:.0f}%"
        if col in ("expansions", "replans"):
            return f"{v:.0f}"
        return f"{v:.3g}" if abs(v) < 100 else f"{v:.0f}"
    return str(v)


def format_table(summary: Sequence[dict[str, Any]]) -> str:
    """The summary as an aligned text table (mission columns only when there are missions)."""
    if not summary:
        return "(no runs)"
    mission = any(r["mode"] == "mission" for r in summary)
    query = any(r["mode"] == "query" for r in summary)
    hide = {"mode"} | (set() if mission else {"baseline", "time_driven_s", "regret", "replans", "replan_ms"})
    if not query:
        hide.add("cost")  # a mission's cost is its time driven
    cols = [c for c in SUMMARY_COLUMNS if c not in hide]
    cells = [[_fmt(r[c], c) for c in cols] for r in summary]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(cols)]
    left = {"scenario", "planner", "baseline"}

    def line(vals: Sequence[str]) -> str:
        return "  ".join(v.ljust(w) if c in left else v.rjust(w) for v, w, c in zip(vals, widths, cols))

    return "\n".join([line(cols), line(["-" * w for w in widths])] + [line(r) for r in cells])


def _jsonable(v: Any) -> Any:
    return None if isinstance(v, float) and not math.isfinite(v) else v


def write_csv(path: str | os.PathLike[str], rows: Sequence[dict[str, Any]]) -> None:
    """Write dictionaries (summary rows or ``RunRecord.to_dict()``) as CSV, atomically; empty
    cells for missing values."""
    buf = io.StringIO()
    cols = list(rows[0]) if rows else []
    w = csv.DictWriter(buf, fieldnames=cols, extrasaction="ignore")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if _jsonable(v) is None else v) for k, v in r.items()})
    data = buf.getvalue().encode("utf-8")
    atomic_write(path, lambda fh: fh.write(data))


def write_json(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as JSON (NaN as null), atomically."""
    def clean(o: Any) -> Any:
        if isinstance(o, dict):
            return {k: clean(v) for k, v in o.items()}
        if isinstance(o, (list, tuple)):
            return [clean(v) for v in o]
        return _jsonable(o)

    data = (json.dumps(clean(obj), indent=2) + "\n").encode("utf-8")
    atomic_write(path, lambda fh: fh.write(data))
