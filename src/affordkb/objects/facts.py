"""What a model's primitives add up to: volumes, mass and centre of mass (ObjectFacts), convex pieces, and
the distance of points to its surface. Poses of bodies and primitives are in :mod:`affordkb.objects.frames`."""

from __future__ import annotations

import numpy as np

from affordkb.objects.frames import body_transform, pose_matrix, primitive_transform
from affordkb.objects.model import ConvexPiece, ObjectFacts, ObjectModel, PartFacts, Primitive

# Polygon resolution of round primitives when turned into convex pieces; circumscribed so that the
# piece contains the true shape (a collision check then errs on the safe side).
ROUND_SEGMENTS = 16


def volume(prim: Primitive) -> float:
    s = prim.size
    if prim.kind == "box":
        return 8.0 * s[0] * s[1] * s[2]
    if prim.kind == "cylinder":
        return np.pi * s[0] ** 2 * 2.0 * s[1]
    if prim.kind == "sphere":
        return 4.0 / 3.0 * np.pi * s[0] ** 3
    if prim.kind == "capsule":
        return np.pi * s[0] ** 2 * 2.0 * s[1] + 4.0 / 3.0 * np.pi * s[0] ** 3
    raise ValueError(f"unknown primitive kind {prim.kind!r}")


def local_points(prim: Primitive, segments: int = ROUND_SEGMENTS, circumscribe: bool = True) -> np.ndarray:
    """Points in the primitive's own frame whose convex hull covers it."""
    s = prim.size
    if prim.kind == "box":
        signs = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], dtype=float)
        return signs * np.asarray(s[:3])
    ang = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    grow = 1.0 / np.cos(np.pi / segments) if circumscribe else 1.0
    if prim.kind == "cylinder":
        r, h = s[0] * grow, s[1]
        ring = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
        return np.vstack([np.hstack([ring, np.full((segments, 1), z)]) for z in (-h, h)])
    if prim.kind in ("sphere", "capsule"):
        r = s[0] * grow / np.cos(np.pi / 8) if circumscribe else s[0]
        h = s[1] if prim.kind == "capsule" else 0.0
        pts = []
        for lat in np.linspace(-np.pi / 2, np.pi / 2, 7):
            zc = r * np.sin(lat)
            rr = r * np.cos(lat)
            off = h if lat >= 0 else -h
            for a in ang:
                pts.append((rr * np.cos(a), rr * np.sin(a), zc + off))
        if h:
            pts += [(r * np.cos(a), r * np.sin(a), z) for a in ang for z in (-h, h)]
        return np.unique(np.round(np.array(pts), 9), axis=0)
    raise ValueError(f"unknown primitive kind {prim.kind!r}")


def _transform(t: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ t[:3, :3].T + t[:3, 3]


def convex_pieces(model: ObjectModel) -> list[ConvexPiece]:
    """One convex piece per primitive, vertices in the object frame (joints closed)."""
    out = []
    for part in model.parts:
        for prim in part.primitives:
            t = primitive_transform(model, part.body, prim)
            out.append(ConvexPiece(part=part.name, vertices=_transform(t, local_points(prim))))
    return out


def object_facts(model: ObjectModel) -> ObjectFacts:
    part_facts = []
    total_m = 0.0
    total_mc = np.zeros(3)
    all_pts = []
    for part in model.parts:
        m = 0.0
        mc = np.zeros(3)
        for prim in part.primitives:
            t = primitive_transform(model, part.body, prim)
            v = volume(prim) * part.material.density
            m += v
            mc += v * t[:3, 3]
            all_pts.append(_transform(t, local_points(prim, segments=64, circumscribe=False)))
        com = mc / m if m > 0 else np.zeros(3)
        part_facts.append(
            PartFacts(
                name=part.name,
                part_class=part.part_class,
                mass=float(m),
                com=tuple(float(c) for c in com),
                material=part.material.name,
                friction=float(part.material.friction),
            )
        )
        total_m += m
        total_mc += mc
    pts = np.vstack(all_pts)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    return ObjectFacts(
        name=model.name,
        category=model.category,
        parts=tuple((p.name, p.part_class) for p in model.parts),
        mass=float(total_m),
        com=tuple(float(c) for c in total_mc / total_m),
        dimensions=tuple(float(c) for c in hi - lo),
        bbox_lo=tuple(float(c) for c in lo),
        bbox_hi=tuple(float(c) for c in hi),
        symmetry=model.symmetry,
        movable=model.movable,
        part_facts=tuple(part_facts),
    )


def primitive_distance(prim: Primitive, pts: np.ndarray) -> np.ndarray:
    """Signed distance of points (in the primitive's frame) to the primitive's surface."""
    s = prim.size
    if prim.kind == "box":
        q = np.abs(pts) - np.asarray(s[:3])
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside = np.minimum(q.max(axis=1), 0.0)
        return outside + inside
    if prim.kind == "cylinder":
        d = np.stack([np.linalg.norm(pts[:, :2], axis=1) - s[0], np.abs(pts[:, 2]) - s[1]], axis=1)
        return np.minimum(d.max(axis=1), 0.0) + np.linalg.norm(np.maximum(d, 0.0), axis=1)
    if prim.kind == "sphere":
        return np.linalg.norm(pts, axis=1) - s[0]
    if prim.kind == "capsule":
        z = np.clip(pts[:, 2], -s[1], s[1])
        return np.linalg.norm(pts - np.stack([0 * z, 0 * z, z], axis=1), axis=1) - s[0]
    raise ValueError(f"unknown primitive kind {prim.kind!r}")


def surface_distance(model: ObjectModel, pts_obj: np.ndarray, body_poses: dict[str, np.ndarray] | None = None):
    """Unsigned distance of points (object frame) to the nearest primitive surface of the model.

    Args:
        model: The object model.
        pts_obj: (n, 3) points in the object frame.
        body_poses: Optional poses of bodies in the object frame (for opened joints); default closed.
    """
    best = np.full(len(pts_obj), np.inf)
    for part in model.parts:
        tb = body_transform(model, part.body) if body_poses is None else body_poses[part.body]
        for prim in part.primitives:
            t = tb @ pose_matrix(prim.pos, prim.quat)
            local = (pts_obj - t[:3, 3]) @ t[:3, :3]
            best = np.minimum(best, np.abs(primitive_distance(prim, local)))
    return best
