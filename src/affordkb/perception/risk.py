"""Collision risk, eq. (2): rho_ij = exp(-lambda_d d_ij) (1 + lambda_t traj(o_i, o_j)).

d_ij is the minimum distance between the objects' convex pieces (python-fcl), traj is 1 when the
gripper's swept volume along the planned approach and lift meets o_j. A broad phase over axis-aligned
boxes skips every pair whose boxes are too far apart for the risk to reach risk_floor, so a scene does far
fewer exact distance calls than it has pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from affordkb.geometry.bodies import Body, box_gap, intersects, min_distance
from affordkb.kb.params import param


@dataclass
class RiskEdge:
    source: str
    target: str
    risk: float
    distance: float
    trajectory: bool


@dataclass
class RiskStats:
    pairs: int = 0
    exact_calls: int = 0  # fcl.distance calls made
    edges: list[RiskEdge] = field(default_factory=list)


def rho(distance: float, trajectory: bool) -> float:
    """Eq. (2)."""
    return math.exp(-param("lambda_d") * distance) * (1.0 + param("lambda_t") * float(trajectory))


def reach(trajectory_possible: bool = True) -> float:
    """The largest distance at which a pair can still reach risk_floor: farther pairs are skipped."""
    top = 1.0 + (param("lambda_t") if trajectory_possible else 0.0)
    return max(0.0, math.log(top / param("risk_floor")) / param("lambda_d"))


def risk_edges(bodies: list[Body], source: str | None = None, path: Body | None = None,
               exclude: frozenset[str] = frozenset()) -> RiskStats:
    """Risk edges at or above risk_floor.

    With `source` (the gripped or to-be-gripped object), edges go from it to every other body, and `path`
    (the hand's swept volume) sets the trajectory term. Without it, every pair of bodies is scored once
    (source and target in name order), with no trajectory term. Bodies named in `exclude` get no edge
    from the source: what it stands on or in touches it by design, not by accident.
    """
    stats = RiskStats()
    floor = param("risk_floor")
    by_name = {b.name: b for b in bodies}
    if source is not None:
        if source not in by_name:
            raise KeyError(f"no body {source!r}; bodies: {sorted(by_name)}")
        pairs = [(by_name[source], b) for b in bodies if b.name != source and b.name not in exclude]
    else:
        pairs = _broad_phase(sorted(bodies, key=lambda b: b.name), reach(False))
    stats.pairs = len(pairs)
    for a, b in pairs:
        traj = path is not None and box_gap(path, b) == 0.0 and intersects(path, b)
        if box_gap(a, b) > reach(traj):  # the boxes bound the pieces: the risk cannot reach the floor
            continue
        stats.exact_calls += 1
        d = min_distance(a, b)
        r = rho(d, traj)
        if r >= floor:
            stats.edges.append(RiskEdge(a.name, b.name, r, d, traj))
    return stats


def _broad_phase(bodies: list[Body], margin: float) -> list[tuple[Body, Body]]:
    """Sort and sweep along x: the pairs whose boxes, grown by margin, overlap on every axis."""
    order = sorted(bodies, key=lambda b: b.lo[0])
    out = []
    for i, a in enumerate(order):
        for b in order[i + 1:]:
            if b.lo[0] - a.hi[0] > margin:
                break
            if box_gap(a, b) <= margin:
                out.append((a, b) if a.name < b.name else (b, a))
    return out
