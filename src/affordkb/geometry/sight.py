"""What a camera sees past convex bodies: the share of points whose line of sight no body crosses."""

from __future__ import annotations

import numpy as np

from affordkb.geometry.hulls import solid_hull


def share_in_sight(points: np.ndarray, eye: np.ndarray, blockers: list[np.ndarray], margin: float) -> float:
    """Of ``points`` (N x 3), the share seen from ``eye``: those whose segment to the eye, from ``margin`` (m) off
    the point, enters none of the convex hulls of the vertex sets ``blockers``. The margin is for a point on a
    part's surface touching the part beside it. 1.0 when there are no points to see (nothing hides nothing).

    Each segment is clipped exactly against each hull's faces (Cyrus-Beck): a wall thinner than any sampling step
    along the line still hides what is behind it."""
    pts = np.asarray(points, dtype=float)
    if len(pts) == 0:
        return 1.0
    eye = np.asarray(eye, dtype=float)
    ray = eye - pts  # P(t) = pts + t ray, t in [t0, 1]
    t0 = np.minimum(margin / np.linalg.norm(ray, axis=1), 1.0)
    hidden = np.zeros(len(pts), dtype=bool)
    for verts in blockers:
        eq = solid_hull(verts)[1].equations  # n.x + d <= 0 inside
        start = pts @ eq[:, :3].T + eq[:, 3]  # N x F: n.P(0) + d
        rate = ray @ eq[:, :3].T  # N x F: d/dt of it
        with np.errstate(divide="ignore", invalid="ignore"):
            cross = -start / rate  # where the segment's line meets each face's plane
        enter = np.max(np.where(rate < 0, cross, -np.inf), axis=1, initial=-np.inf)
        leave = np.min(np.where(rate > 0, cross, np.inf), axis=1, initial=np.inf)
        parallel_out = ((rate == 0) & (start > 0)).any(axis=1)
        hidden |= ~parallel_out & (np.maximum(enter, t0) < np.minimum(leave, 1.0) - 1e-12)
    return float(1.0 - hidden.mean())
