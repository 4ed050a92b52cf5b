"""What a camera sees past convex bodies: the share of points whose line of sight no body crosses."""

from __future__ import annotations

import numpy as np

from affordkb.geometry.hulls import solid_hull

# Points along each line of sight tested against the bodies, and how far short of the point seen the test stops
# (m): a point on a part's surface touches the part beside it, and the last millimetres would find it inside that.
SIGHT_SAMPLES = 32
SIGHT_STOP = 0.003


def share_in_sight(points: np.ndarray, eye: np.ndarray, blockers: list[np.ndarray]) -> float:
    """Of ``points`` (N x 3), the share seen from ``eye``: those whose segment to the eye enters none of the convex
    hulls of the vertex sets ``blockers``. 1.0 when there are no points to see (nothing hides nothing)."""
    pts = np.asarray(points, dtype=float)
    if len(pts) == 0:
        return 1.0
    eye = np.asarray(eye, dtype=float)
    ray = eye - pts
    length = np.linalg.norm(ray, axis=1, keepdims=True)
    t = np.linspace(SIGHT_STOP, 1.0, SIGHT_SAMPLES)[None, :, None] * np.ones((len(pts), 1, 1))
    t = SIGHT_STOP / length[:, None] + t * (1.0 - SIGHT_STOP / length[:, None])  # from SIGHT_STOP off the point
    along = pts[:, None, :] + t * ray[:, None, :]  # N x S x 3, from the point to the eye
    hidden = np.zeros(len(pts), dtype=bool)
    for verts in blockers:
        eq = solid_hull(verts)[1].equations  # a x + b <= 0 inside
        inside = (along @ eq[:, :3].T + eq[:, 3] < -1e-9).all(axis=2)
        hidden |= inside.any(axis=1)
    return float(1.0 - hidden.mean())
