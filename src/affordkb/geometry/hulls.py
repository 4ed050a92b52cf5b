"""The convex hull of a point set as a solid: what collision bodies, perceived parts and their masses are made of.

One qhull call (scipy's default options), and one answer for points that span no volume (a sheet lying on the table,
a few points, a flat model piece): the points are given ``MIN_THICKNESS`` along each axis first, so that every set has
a hull with a volume. Collision bodies (:mod:`affordkb.geometry.bodies`), a perceived part's hull and its mass
(:mod:`affordkb.perception.completion`) and ``ObjectGeometry.from_points`` all take their hull from here.
"""

from __future__ import annotations

import numpy as np
import trimesh
from scipy.spatial import ConvexHull, QhullError

# A point set that spans no volume is given this thickness (m) along each axis, so that it has a hull; the old box
# model of a perceived part floored each side at the same 1 mm.
MIN_THICKNESS = 1e-3


def solid_hull(points: np.ndarray) -> tuple[np.ndarray, ConvexHull]:
    """The points and their convex hull; points that span no volume are first given MIN_THICKNESS along each axis
    (the points, then each moved by MIN_THICKNESS along x, y and z), and those are returned with it."""
    pts = np.asarray(points, dtype=float)
    try:
        h = ConvexHull(pts)
        if h.volume > 0:
            return pts, h
    except (QhullError, ValueError):
        pass
    pts = np.vstack([pts] + [pts + d for d in MIN_THICKNESS * np.eye(3)])
    return pts, ConvexHull(pts)


def hull_mesh(points: np.ndarray) -> trimesh.Trimesh:
    """The points' convex hull as a mesh (trimesh's, of the solid hull's vertices)."""
    pts, h = solid_hull(points)
    return trimesh.convex.convex_hull(pts[h.vertices])


def hull_faces(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """The solid hull as ``fcl.Convex`` takes it: (vertices, flat face list ``3 a b c 3 ...``, number of faces)."""
    pts, h = solid_hull(points)
    faces = np.hstack([np.full((len(h.simplices), 1), 3), h.simplices]).astype(np.int32).ravel()
    return pts, faces, len(h.simplices)
