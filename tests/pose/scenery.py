"""What the pose tests build their synthetic frames from: a camera looking at a point, a table under it."""

from __future__ import annotations

import numpy as np
import trimesh


def look_at(eye, target) -> np.ndarray:
    """Camera-to-world pose of a camera at ``eye`` looking at ``target``, OpenCV axes (y down)."""
    eye, target = np.asarray(eye, dtype=float), np.asarray(target, dtype=float)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, eye
    return T


def table() -> trimesh.Trimesh:
    """A 2 m table whose top is the world's z = 0."""
    t = trimesh.creation.box(extents=(2.0, 2.0, 0.02))
    t.apply_translation((0.0, 0.0, -0.01))
    return t
