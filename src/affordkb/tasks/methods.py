"""The methods a task run compares: the full system, its baselines and its ablations.

A method is a planner criterion set (rules/choice.pl's method/2) plus whether the execution monitor
runs. Baselines are the paper's Table III rows; ablations switch one part of the full method off.
The list is kb/methods.json, which the rules read too: a name here is the name rules/choice.pl and the
grasp planner know, and the name trial rows record (runs/*/trials.jsonl).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from affordkb import paths


@dataclass(frozen=True)
class Method:
    """One way of running a trial."""

    name: str
    planner: str        # the method/2 criteria the grasp planner ranks and filters by
    monitor: bool       # the execution monitor watches collision risk and replans
    title: str          # what the reports call it


REGISTRY = paths.root() / "kb" / "methods.json"


def load_methods(path: Path = REGISTRY) -> tuple[dict[str, Method], dict[str, str]]:
    """The registry's methods by name, in its order, and its ablations (`--ablate PART` -> method name).

    A method with criteria of its own plans as itself; one with "planner" plans as that method does.
    """
    entries = json.loads(path.read_text())["methods"]
    planning = {e["name"] for e in entries if "criteria" in e}  # rules/choice.pl's method/2
    methods: dict[str, Method] = {}
    for e in entries:
        planner = e.get("planner", e["name"])
        if planner not in planning:
            raise ValueError(f"{path}: method {e['name']!r} plans as {planner!r}, which has no criteria")
        methods[e["name"]] = Method(e["name"], planner, bool(e["monitor"]), e["title"])
    return methods, {e["ablates"]: e["name"] for e in entries if "ablates" in e}


METHODS, ABLATIONS = load_methods()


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
