"""One convex-hull helper for collision bodies, perceived parts and point-cloud geometry (geometry.hulls)."""

from __future__ import annotations

import fcl
import numpy as np
import pytest
import trimesh
from scipy.spatial import ConvexHull

from affordkb.geometry.bodies import convex, fcl_faces
from affordkb.geometry.hulls import MIN_THICKNESS, hull_faces, hull_mesh, solid_hull
from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.perception.completion import hull, hull_mass

RNG = np.random.default_rng(3)
CLOUD = RNG.normal(size=(300, 3)) * [0.03, 0.02, 0.05]
SHEET = np.column_stack([RNG.uniform(-0.05, 0.05, (200, 2)), np.full(200, 0.4)])  # lying flat on a table


def test_a_cloud_with_volume_is_qhulls_own():
    pts, h = solid_hull(CLOUD)
    ref = ConvexHull(CLOUD)
    assert np.array_equal(pts, CLOUD)
    assert np.array_equal(h.simplices, ref.simplices) and h.volume == pytest.approx(ref.volume)
    mesh = hull_mesh(CLOUD)  # what perception's part hull was: trimesh's hull of qhull's vertices
    old = trimesh.convex.convex_hull(CLOUD[ref.vertices])
    assert np.array_equal(mesh.vertices, old.vertices) and np.array_equal(mesh.faces, old.faces)
    assert hull(CLOUD).volume == pytest.approx(ref.volume)
    v, faces, n = hull_faces(CLOUD)
    assert n == len(ref.simplices) and faces.reshape(n, 4).tolist() == [[3, *s] for s in ref.simplices.tolist()]
    assert np.array_equal(fcl_faces(CLOUD)[1], faces)


def test_flat_points_get_a_thickness_everywhere():
    pts, h = solid_hull(SHEET)
    assert len(pts) == 4 * len(SHEET) and h.volume > 0
    assert np.ptp(pts[:, 2]) == pytest.approx(MIN_THICKNESS)
    # The collision body of a flat piece (a padded set as before: the points and each moved 1 mm along x, y, z).
    old = (SHEET[:, None, :] + np.array([[0, 0, 0], [1e-3, 0, 0], [0, 1e-3, 0], [0, 0, 1e-3]])[None]).reshape(-1, 3)
    assert {tuple(p) for p in pts} == {tuple(p) for p in old}
    probe = fcl.CollisionObject(fcl.Sphere(1e-4), fcl.Transform(np.array([0.0, 0.0, 0.4 + MIN_THICKNESS + 0.01])))
    d = fcl.distance(convex(SHEET), probe, fcl.DistanceRequest(), fcl.DistanceResult())
    assert d == pytest.approx(0.01 - 1e-4, abs=1e-6)
    # A perceived flat part: a mesh, a mass, and the same hull through ObjectGeometry.from_points.
    assert hull_mesh(SHEET).volume == pytest.approx(h.volume)
    vol, com = hull_mass({"body": [SHEET]})
    assert vol == pytest.approx(h.volume) and com[2] == pytest.approx(0.4 + MIN_THICKNESS / 2, abs=1e-4)
    g = ObjectGeometry.from_points("sheet", {"body": SHEET}, com)
    assert g.parts["body"].volume == pytest.approx(h.volume)
