"""Helpers that lay out primitives for common shapes (hollow cylinders, open boxes, bars)."""

from __future__ import annotations

import numpy as np

from affordkb.objects.model import Primitive

RING_SEGMENTS = 16


def yaw_quat(angle: float) -> tuple[float, float, float, float]:
    return (float(np.cos(angle / 2)), 0.0, 0.0, float(np.sin(angle / 2)))


# Cylinders are along z in MuJoCo; these turn them to lie along x or y.
ALONG_X = (float(np.cos(np.pi / 4)), 0.0, float(np.sin(np.pi / 4)), 0.0)
ALONG_Y = (float(np.cos(np.pi / 4)), float(np.sin(np.pi / 4)), 0.0, 0.0)


def box(cx: float, cy: float, cz: float, sx: float, sy: float, sz: float) -> Primitive:
    """A box by centre and full extents (MuJoCo wants half-extents)."""
    return Primitive("box", (sx / 2, sy / 2, sz / 2), (cx, cy, cz))


def cylinder(cx: float, cy: float, z0: float, radius: float, height: float) -> Primitive:
    """An upright cylinder standing on z0."""
    return Primitive("cylinder", (radius, height / 2), (cx, cy, z0 + height / 2))


FOOT = 0.002  # height of the star-shaped foot under round objects


def foot(radius: float, z0: float = 0.0, height: float = FOOT) -> list[Primitive]:
    """Two thin squares at 0 and 45 degrees, an 8-point star inscribed in ``radius``.

    MuJoCo's convex collider gives a cylinder on the table box a single contact point, so an upright
    cylinder rocks and creeps; box-box contacts give the round object a stable support polygon.
    """
    half = radius / np.sqrt(2)
    return [
        Primitive("box", (half, half, height / 2), (0.0, 0.0, z0 + height / 2)),
        Primitive("box", (half, half, height / 2), (0.0, 0.0, z0 + height / 2), yaw_quat(np.pi / 4)),
    ]


def hex_bar(radius: float, length: float, centre) -> list[Primitive]:
    """A bar of regular hexagonal section along x (circumradius ``radius``), lying on a flat face.

    The hexagon is the union of three rectangles (half-sizes radius/2 by the apothem) turned by 0, 60
    and 120 degrees about the bar's axis; a round handle would roll on the table.
    """
    apothem = radius * np.cos(np.pi / 6)
    c = tuple(float(v) for v in centre)
    out = []
    for k in range(3):
        a = k * np.pi / 3
        quat = (float(np.cos(a / 2)), float(np.sin(a / 2)), 0.0, 0.0)
        out.append(Primitive("box", (length / 2, radius / 2, apothem), c, quat))
    return out


def ring(r_out: float, thickness: float, height: float, z0: float = 0.0, n: int = RING_SEGMENTS) -> list[Primitive]:
    """A hollow cylinder wall made of ``n`` boxes (outer radius, wall thickness, standing on z0)."""
    rc = r_out - thickness / 2
    half_w = r_out * np.tan(np.pi / n)  # wide enough that neighbouring boxes meet on the outside
    out = []
    for i in range(n):
        a = 2 * np.pi * i / n
        out.append(
            Primitive(
                "box",
                (thickness / 2, half_w, height / 2),
                (rc * np.cos(a), rc * np.sin(a), z0 + height / 2),
                yaw_quat(a),
            )
        )
    return out


def open_box(lx: float, ly: float, height: float, wall: float, floor: float) -> tuple[Primitive, list[Primitive]]:
    """A floor and four walls of a container (outer size lx x ly x height, centred, standing on z=0)."""
    base = box(0, 0, floor / 2, lx, ly, floor)
    hz = height - floor
    zc = floor + hz / 2
    walls = [
        box(lx / 2 - wall / 2, 0, zc, wall, ly, hz),
        box(-lx / 2 + wall / 2, 0, zc, wall, ly, hz),
        box(0, ly / 2 - wall / 2, zc, lx - 2 * wall, wall, hz),
        box(0, -ly / 2 + wall / 2, zc, lx - 2 * wall, wall, hz),
    ]
    return base, walls
