"""The methods a task run compares: the full system, its baselines and its ablations.

A method is a planner criterion set (rules/choice.pl's method/2) plus whether the execution monitor
runs. Baselines are the paper's Table III rows; ablations switch one part of the full method off.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Method:
    """One way of running a trial."""

    name: str
    planner: str        # the method/2 criteria the grasp planner ranks and filters by
    monitor: bool       # the execution monitor watches collision risk and replans
    title: str          # what the reports call it


METHODS: dict[str, Method] = {m.name: m for m in (
    Method("geometry", "geometry", False, "Geometry-only"),
    Method("collision", "collision", False, "With collision check"),
    Method("com", "com", False, "With CoM optimization"),
    Method("full", "full", True, "Ours (full)"),
    Method("full-no-monitor", "full", False, "Ours without the execution monitor"),
    Method("full-no-com", "full_no_com", True, "Ours without the CoM term"),
    Method("full-no-rules", "full_no_rules", True, "Ours without knowledge rules"),
)}

# What `--ablate PART` adds to a run.
ABLATIONS = {"monitor": "full-no-monitor", "com": "full-no-com", "rules": "full-no-rules"}


def resolve_methods(names: list[str], ablate: list[str] = ()) -> list[Method]:
    """Methods by name (each may be a comma list), then the ablations asked for, without repeats."""
    out: list[str] = []
    for name in [n.strip() for item in names for n in item.split(",") if n.strip()]:
        if name not in METHODS:
            raise ValueError(f"unknown method {name!r}; methods: {', '.join(METHODS)}")
        out.append(name)
    for part in [p.strip() for item in ablate for p in item.split(",") if p.strip()]:
        if part not in ABLATIONS:
            raise ValueError(f"unknown ablation {part!r}; ablations: {', '.join(ABLATIONS)}")
        out.append(ABLATIONS[part])
    return [METHODS[n] for n in dict.fromkeys(out)]
