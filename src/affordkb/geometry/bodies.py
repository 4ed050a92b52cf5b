"""Collision bodies for python-fcl: convex pieces (``fcl.Convex``) with their bounding box, and the distance,
overlap and box-gap tests between two bodies."""

from __future__ import annotations

import math
from dataclasses import dataclass

import fcl
import numpy as np

from affordkb.geometry.hulls import hull_faces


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


def convex(vertices: np.ndarray) -> fcl.CollisionObject:
    """An fcl.Convex of the hull of the vertices (a degenerate set is padded to a thin volume: hulls.solid_hull)."""
    v, faces, n = hull_faces(vertices)
    return fcl.CollisionObject(fcl.Convex(v, n, faces))


def body(name: str, pieces: list[np.ndarray]) -> Body:
    """A Body from convex pieces given as world-frame vertex arrays."""
    allv = np.vstack(pieces)
    return Body(name, [convex(p) for p in pieces], allv.min(axis=0), allv.max(axis=0))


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


def fcl_faces(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangulated hull of a piece as ``fcl.Convex`` wants it: (vertices, flat face list)."""
    v, faces, _ = hull_faces(vertices)
    return v, faces
