"""The batched separating-axis tests against fcl's GJK, pair by pair, on random swept boxes and convex pieces."""

from __future__ import annotations

import fcl
import numpy as np
import pytest

from affordkb.geometry import separation
from affordkb.geometry.bodies import convex
from affordkb.geometry.sweeps import sweep


def _random_rotation(rng) -> np.ndarray:
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    return q * np.sign(np.diag(r))


def _swept_boxes(rng, n, still_share=0.3):
    """n boxes (corners in the hand boxes' order) and sweeps, a share of them not moving."""
    out = []
    for k in range(n):
        size = rng.uniform(0.005, 0.06, size=3)
        rot = _random_rotation(rng)
        lo = rng.uniform(-0.1, 0.1, size=3)
        corners = np.array([lo + rot @ (size * [i, j, kk]) for i in (0, 1) for j in (0, 1) for kk in (0, 1)])
        offset = np.zeros(3) if k < still_share * n else rng.normal(scale=0.06, size=3)
        out.append((corners, offset))
    return out


def _pieces(rng):
    """Convex pieces: boxes, prisms of 16 sides (a model's cylinders) and clouds of 120 points (perceived hulls,
    with many edges: their last test is fcl's)."""
    shapes = []
    for _ in range(6):
        rot, centre = _random_rotation(rng), rng.uniform(-0.08, 0.08, size=3)
        half = rng.uniform(0.005, 0.05, size=3)
        cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
        shapes.append(centre + (cube * half) @ rot.T)
    for _ in range(4):
        a = np.linspace(0, 2 * np.pi, 16, endpoint=False)
        r, h = rng.uniform(0.01, 0.04), rng.uniform(0.02, 0.1)
        ring = np.column_stack([r * np.cos(a), r * np.sin(a), np.zeros(16)])
        shapes.append(np.vstack([ring, ring + [0, 0, h]]) @ _random_rotation(rng).T + rng.uniform(-0.08, 0.08, 3))
    for _ in range(3):
        shapes.append(rng.normal(scale=0.03, size=(120, 3)) + rng.uniform(-0.08, 0.08, 3))
    return shapes


@pytest.mark.parametrize("seed", range(4))
def test_every_pair_agrees_with_fcl(seed):
    rng = np.random.default_rng(seed)
    boxes, shapes = _swept_boxes(rng, 60), _pieces(rng)
    p = separation.pieces(shapes, list(range(len(shapes))))
    assert p.few_edges[:10].all() and not p.few_edges[10:].any()  # boxes and prisms here, clouds by fcl
    centres = np.array([c.mean(axis=0) + o / 2 for c, o in boxes])
    gens = np.array([np.vstack([(c[[4, 2, 1]] - c[0]) / 2, o / 2]) for c, o in boxes])
    h, j = (a.ravel() for a in np.meshgrid(np.arange(len(boxes)), np.arange(len(shapes)), indexing="ij"))
    ours = separation.overlaps(centres, gens, p, h, j)
    objs = [convex(s) for s in shapes]
    theirs = np.array([fcl.collide(sweep(*boxes[a]), objs[b], fcl.CollisionRequest(), fcl.CollisionResult()) > 0
                       for a, b in zip(h, j)])
    assert ours.sum() > 20 and (~ours).sum() > 20  # both answers are common in this draw
    assert np.array_equal(ours, theirs), [(int(a), int(b)) for a, b in zip(h[ours != theirs], j[ours != theirs])]


def test_edge_against_edge_is_told_apart():
    """Two boxes crossed like a plus sign, their edges a millimetre apart: only an edge-edge axis shows the gap."""
    half = np.array([0.05, 0.005, 0.005])
    cube = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    r45 = np.array([[1, 0, 0], [0, np.sqrt(0.5), -np.sqrt(0.5)], [0, np.sqrt(0.5), np.sqrt(0.5)]])
    bar = (cube * half) @ r45.T  # along x, turned 45 degrees about it: an edge on top
    edge_top = np.sqrt(2) * 0.005
    for gap, expect in ((0.001, False), (-0.001, True)):
        other = (cube * half[[1, 0, 2]]) @ np.array([[np.sqrt(0.5), 0, np.sqrt(0.5)], [0, 1, 0],
                                                     [-np.sqrt(0.5), 0, np.sqrt(0.5)]]).T
        other = other + [0, 0, edge_top + gap + np.sqrt(2) * 0.005]  # along y, an edge at the bottom
        corners = other[[0, 1, 2, 3, 4, 5, 6, 7]]
        p = separation.pieces([bar], [0])
        c = corners.mean(axis=0)
        g = np.vstack([(corners[[4, 2, 1]] - corners[0]) / 2, np.zeros(3)])
        assert separation.overlaps(c[None], g[None], p, np.array([0]), np.array([0]))[0] == expect, gap
