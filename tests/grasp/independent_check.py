"""An independent collision check for tests: FCL triangle meshes (BVH) and hull containment, not the
planner's swept fcl.Convex pieces."""

from __future__ import annotations

import fcl
import numpy as np
import trimesh
from scipy.spatial import ConvexHull


def bvh(mesh: trimesh.Trimesh) -> fcl.CollisionObject:
    m = fcl.BVHModel()
    m.beginModel(len(mesh.vertices), len(mesh.faces))
    m.addSubModel(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int32))
    m.endModel()
    return fcl.CollisionObject(m)


def inside(points: np.ndarray, hull_points: np.ndarray, tol: float = 1e-9) -> bool:
    eq = ConvexHull(hull_points).equations
    return bool(np.any(np.all(points @ eq[:, :3].T + eq[:, 3] <= tol, axis=1)))


def meets(a: np.ndarray, b: trimesh.Trimesh) -> bool:
    """Convex hull of points ``a`` against a convex mesh: surfaces cross, or one holds the other."""
    if np.any(a.max(axis=0) < b.bounds[0]) or np.any(a.min(axis=0) > b.bounds[1]):
        return False
    ha = trimesh.convex.convex_hull(a)
    if fcl.collide(bvh(ha), bvh(b), fcl.CollisionRequest(), fcl.CollisionResult()) > 0:
        return True
    return inside(a, b.vertices) or inside(np.asarray(b.vertices), a)
