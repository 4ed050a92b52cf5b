"""The numpy z-buffer against analytic depth: planes, occlusion, clipping, camera poses, pixel-centre convention."""

import math

import numpy as np
import pytest
import trimesh

from affordkb.pose import render
from affordkb.pose.render import mask_of, render_depth

K = np.array([[100.0, 0.0, 32.0], [0.0, 100.0, 32.0], [0.0, 0.0, 1.0]])
SHAPE = (64, 64)
EYE = np.eye(4)


def quad(x0, x1, y0, y1):
    """A rectangle in the object's z = 0 plane, two triangles."""
    v = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
    return v, np.array([[0, 1, 2], [0, 2, 3]])


def pose(R=None, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.eye(3) if R is None else R
    T[:3, 3] = t
    return T


def rot_x(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[1.0, 0.0, 0.0], [0.0, math.cos(a), -math.sin(a)], [0.0, math.sin(a), math.cos(a)]])


def rays(shape, k):
    """Per pixel, the camera ray through its centre (u + 0.5, v + 0.5), scaled to z = 1."""
    v, u = np.mgrid[0 : shape[0], 0 : shape[1]]
    return np.stack([(u + 0.5 - k[0, 2]) / k[0, 0], (v + 0.5 - k[1, 2]) / k[1, 1], np.ones(shape)], axis=-1)


def test_square_facing_the_camera_renders_its_depth_inside_its_projection_with_centres_at_half_pixels():
    """At 1 m with f = 100 and c = 32, image x = 100 X + 32. The square spans image x 10.2 .. 40.8 and y
    5.6 .. 20.4; a pixel is covered when its centre (u + 0.5, v + 0.5) is inside: u = 10 .. 40, v = 6 .. 19.
    (With centres at integers it would be u = 11 .. 40, v = 6 .. 20.)"""
    v, f = quad((10.2 - 32) / 100, (40.8 - 32) / 100, (5.6 - 32) / 100, (20.4 - 32) / 100)
    depth = render_depth(v, f, pose(t=(0.0, 0.0, 1.0)), K, EYE, SHAPE)
    expected = np.zeros(SHAPE, dtype=bool)
    expected[6:20, 10:41] = True
    assert depth.shape == SHAPE
    assert np.array_equal(mask_of(depth), expected)  # no hole along the shared diagonal either
    assert np.allclose(depth[expected], 1.0, atol=1e-12)
    assert np.all(depth[~expected] == 0.0)


def test_tilted_plane_matches_the_analytic_plane():
    R, t = rot_x(35.0), np.array([0.05, -0.02, 1.0])
    v, f = quad(-0.6, 0.6, -0.6, 0.6)
    depth = render_depth(v, f, pose(R, t), K, EYE, SHAPE)
    normal = R[:, 2]
    analytic = (normal @ t) / (rays(SHAPE, K) @ normal)  # z of the ray through each pixel centre on the plane
    seen = mask_of(depth)
    assert seen.mean() > 0.5
    assert np.allclose(depth[seen], analytic[seen], rtol=1e-9)
    assert depth[seen].max() - depth[seen].min() > 0.2  # really tilted: linear-in-z interpolation would bend it


def test_nearer_box_occludes_a_farther_one_whatever_the_face_order():
    near = trimesh.creation.box(extents=(0.1, 0.1, 0.1), transform=pose(t=(0.0, 0.0, 0.5)))
    far = trimesh.creation.box(extents=(0.4, 0.4, 0.4), transform=pose(t=(0.0, 0.0, 1.0)))
    both = trimesh.util.concatenate([far, near])
    depth = render_depth(both.vertices, both.faces, EYE, K, EYE, SHAPE)
    assert depth[32, 32] == pytest.approx(0.45)  # the near box's front face
    # Pixel (50, 32) is at x = 0.185 on the z = 1 plane: beside the near box, on the far box's front face.
    assert depth[32, 50] == pytest.approx(0.8)
    reverse = render_depth(both.vertices, both.faces[::-1], EYE, K, EYE, SHAPE)
    assert np.array_equal(depth, reverse)


def test_a_floor_reaching_behind_the_camera_is_clipped_not_dropped():
    """The floor y = 0.3 (below the camera; OpenCV y points down) from z = -1 to z = 4: each triangle has a
    vertex behind the camera. Below the horizon, pixel row v sees it at z = 0.3 f / (v + 0.5 - cy)."""
    v = np.array([[-5.0, 0.3, -1.0], [5.0, 0.3, -1.0], [5.0, 0.3, 4.0], [-5.0, 0.3, 4.0]])
    f = np.array([[0, 1, 2], [0, 2, 3]])
    depth = render_depth(v, f, EYE, K, EYE, SHAPE)
    rows = np.arange(SHAPE[0])
    analytic = 0.3 * K[1, 1] / (rows + 0.5 - K[1, 2])
    visible_rows = (analytic > 0) & (analytic < 3.5)
    assert visible_rows.sum() > 20
    assert np.allclose(depth[visible_rows], analytic[visible_rows][:, None], rtol=1e-9)
    assert np.all(depth[rows < K[1, 2]] == 0.0)  # above the horizon: nothing


def test_rendering_in_small_chunks_gives_the_same_image(monkeypatch):
    mesh = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    whole = render_depth(mesh.vertices, mesh.faces, pose(t=(0.0, 0.0, 0.4)), K, EYE, SHAPE)
    monkeypatch.setattr(render, "_CHUNK_SAMPLES", 50)
    chunked = render_depth(mesh.vertices, mesh.faces, pose(t=(0.0, 0.0, 0.4)), K, EYE, SHAPE)
    assert mask_of(whole).sum() > 100
    assert np.array_equal(whole, chunked)


def test_mesh_entirely_behind_the_camera_renders_nothing():
    v, f = quad(-1.0, 1.0, -1.0, 1.0)
    assert not render_depth(v, f, pose(t=(0.0, 0.0, -1.0)), K, EYE, SHAPE).any()


def test_camera_pose_and_back_projection_agree():
    """A camera 2 m above the world origin looking straight down (OpenCV axes: x = world x, y = -world y,
    z = -world z), a square lying at world z = 0.5. Every rendered pixel back-projected with the repository's
    formula x = (u + 0.5 - cx) z / fx and taken to the world by the extrinsics lands on the square."""
    extrinsics = pose(np.diag([1.0, -1.0, -1.0]), (0.0, 0.0, 2.0))
    v, f = quad(-0.1, 0.2, -0.15, 0.1)
    obj = pose(t=(0.0, 0.0, 0.5))
    depth = render_depth(v, f, obj, K, extrinsics, SHAPE)
    seen = mask_of(depth)
    assert seen.sum() > 100
    assert np.allclose(depth[seen], 1.5)
    z = depth[seen]
    cam = rays(SHAPE, K)[seen] * z[:, None]
    world = cam @ extrinsics[:3, :3].T + extrinsics[:3, 3]
    assert np.allclose(world[:, 2], 0.5)
    assert world[:, 0].min() >= -0.1 - 1e-9 and world[:, 0].max() <= 0.2 + 1e-9
    assert world[:, 1].min() >= -0.15 - 1e-9 and world[:, 1].max() <= 0.1 + 1e-9


def test_mask_of():
    depth = np.array([[0.0, 1.0], [np.nan, 0.3]])
    assert np.array_equal(mask_of(depth), [[False, True], [False, True]])


def test_bad_inputs_are_named():
    v, f = quad(-1.0, 1.0, -1.0, 1.0)
    with pytest.raises(ValueError, match=r"vertices must be an Nx3 array, got shape \(4, 2\)"):
        render_depth(v[:, :2], f, EYE, K, EYE, SHAPE)
    with pytest.raises(ValueError, match="faces index vertices 0..3"):
        render_depth(v, f + 2, EYE, K, EYE, SHAPE)
    with pytest.raises(ValueError, match=r"intrinsics must be a 3x3 matrix, got shape \(3, 4\)"):
        render_depth(v, f, EYE, np.zeros((3, 4)), EYE, SHAPE)
    with pytest.raises(ValueError, match=r"extrinsics must be a 4x4 matrix"):
        render_depth(v, f, EYE, K, np.eye(3), SHAPE)
    with pytest.raises(ValueError, match="shape must be"):
        render_depth(v, f, EYE, K, EYE, (0, 64))
