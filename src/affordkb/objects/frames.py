"""Frames of primitive-based models: quaternions to matrices, 4x4 poses, body and primitive poses."""

from __future__ import annotations

import numpy as np

from affordkb.objects.model import ObjectModel, Primitive


def quat_to_mat(q) -> np.ndarray:
    """Rotation matrix of a (w, x, y, z) quaternion."""
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def pose_matrix(pos, quat) -> np.ndarray:
    t = np.eye(4)
    t[:3, :3] = quat_to_mat(quat)
    t[:3, 3] = pos
    return t


def body_transform(model: ObjectModel, body: str) -> np.ndarray:
    """Pose of a body in the object frame with every joint at zero (closed)."""
    t = np.eye(4)
    while body != "main":
        b = model.body(body)
        t = pose_matrix(b.pos, b.quat) @ t
        body = b.parent
    return t


def primitive_transform(model: ObjectModel, body: str, prim: Primitive) -> np.ndarray:
    return body_transform(model, body) @ pose_matrix(prim.pos, prim.quat)
