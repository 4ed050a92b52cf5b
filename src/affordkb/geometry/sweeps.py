"""Swept volumes: the exact volume a box sweeps when translated, and the hand's boxes swept along a path of
gripper poses (one convex piece per segment)."""

from __future__ import annotations

import fcl
import numpy as np
from scipy.spatial import ConvexHull

from affordkb.geometry.bodies import Body, body
from affordkb.kb.params import param

# The unit cube's corners in the hand boxes' corner order (see affordkb.grasp.gripper.HandPiece).
_CUBE = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)
# Hull faces of a box swept along a translation, by the signs of the translation in the box's frame:
# every box with its corners in one order is an affine image of the unit cube, and the swept hull's
# faces (a zonotope's) depend only on those signs. One qhull call per sign pattern, ever.
_SWEEP_FACES: dict[tuple[int, int, int], tuple[np.ndarray, int, np.ndarray]] = {}


def _sweep_faces(key: tuple[int, int, int]) -> tuple[np.ndarray, int, np.ndarray]:
    """(indices of the 16 points that are hull vertices, face count, fcl face list) for a sign pattern."""
    if key not in _SWEEP_FACES:
        pts = np.vstack([_CUBE, _CUBE + 0.7 * np.array(key, dtype=float)])
        hull = ConvexHull(pts)
        used = np.unique(hull.simplices)
        remap = np.full(len(pts), -1)
        remap[used] = np.arange(len(used))
        tri = remap[hull.simplices]
        faces = np.hstack([np.full((len(tri), 1), 3), tri]).ravel().astype(np.int64)
        _SWEEP_FACES[key] = (used, len(tri), faces)
    return _SWEEP_FACES[key]


def sweep(corners: np.ndarray, offset: np.ndarray) -> fcl.CollisionObject:
    """The exact volume a box (corners in the hand boxes' order) sweeps when translated by ``offset``."""
    edges = corners[[4, 2, 1]] - corners[0]
    lengths = np.linalg.norm(edges, axis=1)
    local = (edges @ offset) / lengths**2
    tol = 1e-9 * (1.0 + np.abs(local).max())
    key = tuple(int(v) for v in np.sign(np.where(np.abs(local) < tol, 0.0, local)))
    if sum(k != 0 for k in key) <= 1:  # still, or moving along one of its edges: the sweep is a box
        rot = edges / lengths[:, None]
        rot = rot.T if np.linalg.det(rot) > 0 else (rot * np.array([[-1.0], [1.0], [1.0]])).T
        size = lengths + np.abs(local) * lengths
        centre = corners.mean(axis=0) + offset / 2
        return fcl.CollisionObject(fcl.Box(*size), fcl.Transform(rot, centre))
    used, n_faces, faces = _sweep_faces(key)
    pts = np.vstack([corners, corners + offset])[used]
    return fcl.CollisionObject(fcl.Convex(pts, n_faces, faces))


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
