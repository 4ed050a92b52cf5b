"""Rates over trials, as the paper defines them.

- success: the task's goal holds at the end (and its part constraint, e.g. the knife held by its handle);
- pick / place: the object was lifted in a held grasp / the goal's placement holds;
- collision rate: trials that displaced a non-target object by more than 1 cm;
- grasp stability: trials whose grasp held through lift and transport without slipping (slip below the
  thresholds in tasks/params.json); a trial that never held the object is not a stable hold;
- grip force: mean finger normal force (N) while holding, over trials that held the object.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass


@dataclass(frozen=True)
class Summary:
    """The rates of one (task, method) over its trials; rates are percentages."""

    task: str
    method: str
    n: int
    success: float
    success_ci: tuple[float, float]
    pick: float
    place: float
    collision: float
    stability: float
    grip_force: float | None
    replans: float
    errors: int
    seconds: float


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval of k successes in n trials, in percent: 20 trials leave wide intervals.

    scipy's (``binomtest(k, n).proportion_ci(method="wilson")``, no continuity correction) at the confidence whose
    normal quantile is ``z`` (1.96: 95.00004%), so the bounds are the textbook formula's with that z."""
    from scipy.stats import binomtest, norm  # here: scipy.stats takes a while to import

    if n == 0:
        return (0.0, 0.0)
    ci = binomtest(k, n).proportion_ci(confidence_level=2 * norm.cdf(z) - 1, method="wilson")
    return (100 * max(0.0, ci.low), 100 * min(1.0, ci.high))


def _pct(rows: list[dict], key: str) -> float:
    return 100.0 * sum(bool(r.get(key)) for r in rows) / len(rows) if rows else 0.0


def summarize_group(task: str, method: str, rows: list[dict]) -> Summary:
    held = [r["grip_force"] for r in rows if r.get("grip_force") is not None and r.get("pick")]
    k = sum(bool(r["success"]) for r in rows)
    return Summary(
        task=task, method=method, n=len(rows),
        success=_pct(rows, "success"), success_ci=wilson(k, len(rows)),
        pick=_pct(rows, "pick"), place=_pct(rows, "place"),
        collision=_pct(rows, "collision"), stability=_pct(rows, "stable"),
        grip_force=sum(held) / len(held) if held else None,
        replans=sum(r.get("replans", 0) for r in rows) / len(rows) if rows else 0.0,
        errors=sum(1 for r in rows if r.get("error")),
        seconds=sum(r.get("seconds", 0.0) for r in rows),
    )


def summarize(rows: list[dict]) -> dict[tuple[str, str], Summary]:
    """One Summary per (task, method), over every seed and disturbance setting in the rows."""
    groups: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for r in rows:
        groups[(r["task"], r["method"])].append(r)
    return {k: summarize_group(*k, v) for k, v in sorted(groups.items())}


def overall(rows: list[dict], method: str) -> Summary:
    """One method's rates over every task in the rows."""
    return summarize_group("all", method, [r for r in rows if r["method"] == method])
