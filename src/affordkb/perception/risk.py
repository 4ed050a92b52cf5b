"""Collision risk, eq. (2): rho_ij = exp(-lambda_d d_ij) (1 + lambda_t traj(o_i, o_j)).

d_ij is the minimum distance between the objects' convex pieces (python-fcl), traj is 1 when the
gripper's swept volume along the planned approach and lift meets o_j. A broad phase over axis-aligned
boxes skips every pair whose boxes are too far apart for the risk to reach risk_floor, so a scene does far
fewer exact distance calls than it has pairs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import fcl
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from affordkb.kb.params import param


@dataclass
class Body:
    """An object's collision geometry in the world frame: convex pieces and their bounding box.

    The pieces are built once; `move` sets where the body is now relative to where it was built, so a
    monitor updates a moving object's risk every control step without rebuilding hulls.
    """

    name: str
    pieces: list[fcl.CollisionObject]
    lo: np.ndarray
    hi: np.ndarray
    _corners: np.ndarray | None = None

    def move(self, delta: np.ndarray) -> None:
        """Place the body at `delta` (4x4) applied to the pose it was built at."""
        if self._corners is None:
            self._corners = np.array([[x, y, z] for x in (self.lo[0], self.hi[0]) for y in (self.lo[1], self.hi[1])
                                      for z in (self.lo[2], self.hi[2])])
        tf = fcl.Transform(delta[:3, :3], delta[:3, 3])
        for p in self.pieces:
            p.setTransform(tf)
        c = self._corners @ delta[:3, :3].T + delta[:3, 3]
        self.lo, self.hi = c.min(axis=0), c.max(axis=0)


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


def convex(vertices: np.ndarray) -> fcl.CollisionObject:
    """An fcl.Convex of the hull of the vertices (a degenerate set is padded to a thin volume)."""
    v = np.asarray(vertices, dtype=float)
    try:
        hull = ConvexHull(v)
    except QhullError:
        pad = np.array([[0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]])
        v = (v[:, None, :] + pad[None]).reshape(-1, 3)
        hull = ConvexHull(v)
    faces = np.hstack([np.full((len(hull.simplices), 1), 3), hull.simplices]).ravel()
    return fcl.CollisionObject(fcl.Convex(v, len(hull.simplices), faces))


def body(name: str, pieces: list[np.ndarray]) -> Body:
    """A Body from convex pieces given as world-frame vertex arrays."""
    allv = np.vstack(pieces)
    return Body(name, [convex(p) for p in pieces], allv.min(axis=0), allv.max(axis=0))


def hand_box(pose: np.ndarray) -> np.ndarray:
    """Corners (8, 3) of the hand's box at a 4x4 gripper pose (z along the approach, fingertips at origin)."""
    ex, ey, ez = param("hand_extent_x"), param("hand_extent_y"), param("hand_extent_z")
    corners = np.array([[sx * ex / 2, sy * ey / 2, z] for sx in (-1, 1) for sy in (-1, 1) for z in (-ez, 0.0)])
    return corners @ pose[:3, :3].T + pose[:3, 3]


def swept_volume(path: list[np.ndarray]) -> Body:
    """The hand swept along a path of gripper poses: one convex piece per segment (hull of both boxes)."""
    if len(path) < 2:
        raise ValueError("a swept volume needs a path of at least two gripper poses")
    pieces = [np.vstack([hand_box(a), hand_box(b)]) for a, b in zip(path, path[1:])]
    return body("gripper_path", pieces)


def min_distance(a: Body, b: Body) -> float:
    """Smallest distance between any piece of a and any piece of b; 0 when they touch or overlap."""
    best = math.inf
    req = fcl.DistanceRequest()
    for pa in a.pieces:
        for pb in b.pieces:
            d = fcl.distance(pa, pb, req, fcl.DistanceResult())
            best = min(best, max(0.0, d))
    return best


def intersects(a: Body, b: Body) -> bool:
    req = fcl.CollisionRequest()
    return any(fcl.collide(pa, pb, req, fcl.CollisionResult()) > 0 for pa in a.pieces for pb in b.pieces)


def box_gap(a: Body, b: Body) -> float:
    d = np.maximum(0.0, np.maximum(a.lo - b.hi, b.lo - a.hi))
    return float(np.linalg.norm(d))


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
