"""Anchors (pose/anchors.py): the detection's box grown by 10 %, the crop cut from an RGB-D frame, the views kept.

The frame is built by hand: a tilted plane's depth seen by a pinhole camera placed somewhere in the world, so
the crop's intrinsics and world points can be checked against the full frame's own back-projection.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scenery import look_at
from scipy.spatial.transform import Rotation

from affordkb.perception.frame import RGBDFrame
from affordkb.pose.anchors import Anchor, AnchorSet, cut_anchor, grow_box
from affordkb.pose.errors import PoseInputError
from affordkb.pose.params import pose_params

H, W = 48, 64
K = np.array([[80.0, 0.0, 31.0], [0.0, 82.0, 25.0], [0.0, 0.0, 1.0]])
PARAMS = pose_params().anchors


def camera_pose() -> np.ndarray:
    """A camera-to-world pose that is neither the identity nor axis-aligned."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [-120.0, 10.0, 35.0], degrees=True).as_matrix()
    T[:3, 3] = (0.3, -0.4, 0.9)
    return T


def plane_frame(rgb: bool = True) -> RGBDFrame:
    """A tilted plane: depth 0.6 m at the left edge, 0.66 m at the right, a little deeper downwards."""
    v, u = np.mgrid[0:H, 0:W]
    depth = 0.6 + 0.001 * u + 0.0005 * v
    colour = (np.random.default_rng(0).integers(0, 256, (H, W, 3))).astype(np.uint8) if rgb else None
    return RGBDFrame(depth=depth, intrinsics=K.copy(), extrinsics=camera_pose(), rgb=colour, time=1.25)


def rect_mask(x0: int, y0: int, x1: int, y1: int) -> np.ndarray:
    m = np.zeros((H, W), dtype=bool)
    m[y0:y1, x0:x1] = True
    return m


def ray(k: np.ndarray, u: float, v: float) -> np.ndarray:
    """The camera ray through pixel (u, v)'s centre, scaled to z = 1 (the repository's +0.5 convention)."""
    return np.array([(u + 0.5 - k[0, 2]) / k[0, 0], (v + 0.5 - k[1, 2]) / k[1, 1], 1.0])


# -- grow_box ------------------------------------------------------------------------------------------------
def test_grow_box_grows_ten_percent_of_width_and_height_on_each_side():
    assert grow_box((10, 20, 30, 60), (100, 100), 0.1) == (8, 16, 32, 64)  # 20 wide: 2 px; 40 tall: 4 px


def test_grow_box_rounds_outwards_so_the_grown_box_contains_the_exact_one():
    # 5 px: 0.5 px each side; floor on the low corner, ceil on the high one
    assert grow_box((10, 10, 15, 15), (100, 100), 0.1) == (9, 9, 16, 16)


def test_grow_box_is_clipped_at_the_image_edges():
    assert grow_box((0, 1, 20, 10), (100, 120), 0.1) == (0, 0, 22, 11)
    assert grow_box((110, 90, 120, 100), (100, 120), 0.1) == (109, 89, 120, 100)


def test_a_box_fully_off_the_image_raises_naming_it():
    with pytest.raises(PoseInputError, match=r"box \(200, 10, 220, 30\) lies off the 120x100 image"):
        grow_box((200, 10, 220, 30), (100, 120), 0.1)
    with pytest.raises(PoseInputError, match="off"):
        grow_box((-50, -50, -30, -30), (100, 120), 0.1)


@pytest.mark.parametrize("box", [(10, 10, 10, 20), (10, 20, 30, 20), (30, 10, 20, 20)])
def test_an_empty_box_raises(box):
    with pytest.raises(PoseInputError, match=r"box .* is empty"):
        grow_box(box, (100, 100), 0.1)


# -- cut_anchor ----------------------------------------------------------------------------------------------
def test_cut_anchor_crops_the_grown_box_of_the_mask():
    frame = plane_frame()
    mask = rect_mask(20, 10, 36, 21)  # bounding box (20, 10, 36, 21): 16 x 11 px
    a = cut_anchor(frame, mask, "plate0")
    # grown by 1.6 px in x and 1.1 px in y, outwards: (18.4, 8.9, 37.6, 22.1) -> (18, 8, 38, 23)
    assert a.box == (18, 8, 38, 23)
    assert a.depth.shape == a.mask.shape == (15, 20)
    assert a.rgb.shape == (15, 20, 3)
    np.testing.assert_array_equal(a.depth, frame.depth[8:23, 18:38])
    np.testing.assert_array_equal(a.rgb, frame.rgb[8:23, 18:38])
    np.testing.assert_array_equal(a.mask, mask[8:23, 18:38])
    assert a.mask.sum() == mask.sum()
    assert a.name == "plate0" and a.time == 1.25
    np.testing.assert_array_equal(a.extrinsics, frame.extrinsics)


def test_cut_anchor_uses_a_given_box_grown():
    frame = plane_frame()
    mask = rect_mask(20, 10, 36, 21)
    a = cut_anchor(frame, mask, "plate0", box=(15, 5, 45, 25))  # 30 x 20: 3 px and 2 px more each side
    assert a.box == (12, 3, 48, 27)
    assert a.depth.shape == (24, 36)


def test_the_crops_intrinsics_back_project_a_pixel_as_the_full_frame_does():
    frame = plane_frame()
    a = cut_anchor(frame, rect_mask(20, 10, 36, 21), "plate0")
    x0, y0 = a.box[:2]
    np.testing.assert_array_equal(a.intrinsics[[0, 1], [0, 1]], K[[0, 1], [0, 1]])  # focal lengths unchanged
    for u, v in [(x0, y0), (25, 14), (37, 22)]:
        z = frame.depth[v, u]
        assert a.depth[v - y0, u - x0] == z
        np.testing.assert_allclose(ray(a.intrinsics, u - x0, v - y0) * z, ray(K, u, v) * z, rtol=0, atol=1e-12)


def test_the_anchors_world_points_are_the_frames_points_of_the_mask():
    frame = plane_frame()
    mask = rect_mask(20, 10, 36, 21)
    a = cut_anchor(frame, mask, "plate0")
    np.testing.assert_allclose(a.points, frame.points(mask), rtol=0, atol=1e-12)
    assert a.points.shape == (int(mask.sum()), 3)
    # and they are where the camera's rays meet the plane: pixel (20, 10), the mask's first, by hand
    z = frame.depth[10, 20]
    E = frame.extrinsics
    np.testing.assert_allclose(a.points[0], E[:3, :3] @ (ray(K, 20, 10) * z) + E[:3, 3], atol=1e-12)
    view = a.points.mean(axis=0) - E[:3, 3]
    np.testing.assert_allclose(a.view, view / np.linalg.norm(view))


def test_cut_anchor_without_rgb_keeps_rgb_none():
    assert cut_anchor(plane_frame(rgb=False), rect_mask(20, 10, 36, 21), "plate0").rgb is None


def test_nan_depth_outside_the_mask_is_no_problem():
    frame = plane_frame()
    depth = frame.depth.copy()
    depth[9, 19] = np.nan  # inside the grown box, outside the mask
    a = cut_anchor(dataclasses.replace(frame, depth=depth), rect_mask(20, 10, 36, 21), "plate0")
    assert len(a.points) == 16 * 11 and np.isfinite(a.points).all()


def test_an_empty_mask_raises():
    with pytest.raises(PoseInputError, match="mask of plate0 is empty"):
        cut_anchor(plane_frame(), np.zeros((H, W), dtype=bool), "plate0")


def test_a_mask_of_the_wrong_shape_raises_naming_both_shapes():
    with pytest.raises(PoseInputError, match=r"mask of plate0 has shape \(48, 63\), the frame is \(48, 64\)"):
        cut_anchor(plane_frame(), np.ones((H, W - 1), dtype=bool), "plate0")


def test_nan_depth_inside_the_mask_raises_counting_it():
    frame = plane_frame()
    depth = frame.depth.copy()
    depth[12, 22] = depth[15, 30] = np.nan
    with pytest.raises(PoseInputError, match="depth of plate0 has 2 NaN pixels in its mask"):
        cut_anchor(dataclasses.replace(frame, depth=depth), rect_mask(20, 10, 36, 21), "plate0")


def test_too_few_masked_pixels_with_depth_raises_saying_how_many():
    frame = plane_frame()
    depth = frame.depth.copy()
    depth[10:21, 20:36] = 0.0  # the mask's 176 pixels: no depth ...
    depth[10, 20:30] = 0.7  # ... but for 10 of them
    with pytest.raises(PoseInputError, match=f"plate0 has 10 masked pixels with depth; an anchor needs "
                                             f"{PARAMS.min_points}"):
        cut_anchor(dataclasses.replace(frame, depth=depth), rect_mask(20, 10, 36, 21), "plate0")
    # the same crop with a lower threshold is an anchor of those 10 points
    a = cut_anchor(dataclasses.replace(frame, depth=depth), rect_mask(20, 10, 36, 21), "plate0",
                   params=dataclasses.replace(PARAMS, min_points=10))
    assert len(a.points) == 10


def test_a_box_off_the_image_is_an_error_of_cut_anchor_too():
    with pytest.raises(PoseInputError, match="off"):
        cut_anchor(plane_frame(), rect_mask(20, 10, 36, 21), "plate0", box=(100, 100, 120, 120))


# -- AnchorSet -----------------------------------------------------------------------------------------------
CENTRE = np.array([0.1, 0.2, 0.8])


def seen_from(azimuth_deg: float, name: str = "mug0", centre: np.ndarray = CENTRE) -> Anchor:
    """An anchor of points about ``centre`` seen by a camera 0.5 m away at the object's height, at an azimuth
    about the vertical through the object (so two azimuths differ by exactly their angle of view)."""
    a = np.radians(azimuth_deg)
    eye = centre + 0.5 * np.array([np.cos(a), np.sin(a), 0.0])
    pts = centre + np.random.default_rng(1).normal(0.0, 0.01, (60, 3))
    pts += centre - pts.mean(axis=0)  # centroid exactly at the centre
    return Anchor(name=name, box=(0, 0, 8, 8), rgb=None, depth=np.zeros((8, 8)), mask=np.ones((8, 8), dtype=bool),
                  intrinsics=K.copy(), extrinsics=look_at(eye, centre), points=pts, time=azimuth_deg)


def test_a_view_10_degrees_from_a_kept_one_is_not_kept_one_30_degrees_away_is():
    assert PARAMS.new_view_deg == 20.0  # the test's angles sit either side of it
    s = AnchorSet()
    first = seen_from(0.0)
    assert s.offer(first)
    assert not s.offer(seen_from(10.0))
    assert len(s) == 1
    assert s.offer(seen_from(30.0))
    assert [a.time for a in s.anchors] == [0.0, 30.0]
    assert not s.offer(seen_from(15.0))  # 15 from the first and from the second
    assert s.offer(seen_from(-25.0))


def test_the_cap_keeps_the_first_anchor_and_drops_the_oldest_after_it():
    s = AnchorSet(params=dataclasses.replace(PARAMS, cap=3))
    for az in (0.0, 30.0, 60.0, 90.0, 120.0):
        assert s.offer(seen_from(az))
        assert len(s) <= 3
    assert [a.time for a in s.anchors] == [0.0, 90.0, 120.0]
    assert len(s.poses) == 3


def test_views_are_compared_in_the_object_frame_when_poses_are_given():
    """A still camera, an object that turned 40 degrees about the vertical: a new side shows, a new anchor."""
    s = AnchorSet()
    still = seen_from(0.0)
    pose0 = np.eye(4)
    pose0[:3, 3] = CENTRE
    turned = pose0.copy()
    turned[:3, :3] = Rotation.from_euler("z", 40.0, degrees=True).as_matrix()
    nudged = pose0.copy()
    nudged[:3, :3] = Rotation.from_euler("z", 10.0, degrees=True).as_matrix()
    assert s.offer(still, pose0)
    assert not s.offer(dataclasses.replace(still, time=1.0), nudged)  # turned 10 degrees: the same side
    assert s.offer(dataclasses.replace(still, time=2.0), turned)
    assert [a.time for a in s.anchors] == [0.0, 2.0]
    np.testing.assert_array_equal(s.poses[1], turned)
    # without poses the same world view is no news
    plain = AnchorSet()
    assert plain.offer(still) and not plain.offer(dataclasses.replace(still, time=2.0))


def test_nearest_gives_the_anchor_seen_from_the_closest_direction():
    s = AnchorSet()
    for az in (0.0, 60.0, 120.0):
        s.offer(seen_from(az))
    view = -np.array([np.cos(np.radians(70.0)), np.sin(np.radians(70.0)), 0.0])  # looking from azimuth 70
    assert s.nearest(view).time == 60.0
    with pytest.raises(PoseInputError, match="no anchors"):
        AnchorSet().nearest(view)
