"""Cameras: RGB, metric depth, segmentation by object and part, and world point clouds on the true surface."""

import numpy as np
import pytest

from affordkb.objects.facts import surface_distance
from affordkb.sim.camera import Cameras
from affordkb.sim.env import make_env
from affordkb.sim.scene import clutter_scene, single_object_scene


@pytest.fixture(scope="module")
def mug_env():
    env = make_env(single_object_scene("Mug", seed=4, xy=(0.05, 0.02), yaw=2.0))
    env.settle(10)
    return env


@pytest.mark.parametrize("camera", ["agentview", "frontview", "birdview"])
def test_point_cloud_lies_on_the_true_surface(mug_env, camera):
    frame = Cameras(mug_env).render(camera)
    mask = frame.object_mask("mug0")
    assert mask.sum() > 50
    pts = frame.point_cloud(mask)
    pose = mug_env.object_pose_matrix("mug0")
    local = (pts - pose[:3, 3]) @ pose[:3, :3]
    dist = surface_distance(mug_env.layout.model("mug0"), local)
    assert dist.max() < 0.005, f"max {dist.max() * 1000:.1f} mm"
    # The check can fail: against a mug moved 2 cm, many of the same points are off its surface.
    shifted = surface_distance(mug_env.layout.model("mug0"), local + [0.02, 0, 0])
    assert np.mean(shifted > 0.005) > 0.2


def test_images_and_calibration(mug_env):
    frame = Cameras(mug_env, width=160, height=120).render("agentview")
    assert frame.rgb.shape == (120, 160, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (120, 160) and frame.depth.dtype == np.float32
    assert 0.3 < float(np.median(frame.depth)) < 3.0  # metres, not the raw [0, 1] buffer
    assert frame.intrinsics.shape == (3, 3) and frame.extrinsics.shape == (4, 4)
    # The image is top row first: the table (close, bottom of the view) is nearer than the far wall.
    assert frame.depth[-1].mean() < frame.depth[0].mean()
    # The extrinsics put the camera where the model says it is.
    cid = mug_env.sim.model.camera_name2id("agentview")
    assert np.allclose(frame.extrinsics[:3, 3], mug_env.sim.data.cam_xpos[cid])


def test_segmentation_maps_to_objects_and_parts(mug_env):
    frame = Cameras(mug_env).render("agentview", rgb=False, depth=False)
    assert frame.rgb is None and frame.depth is None
    handle = frame.part_mask("mug0", "handle")
    body = frame.part_mask("mug0", "body")
    assert handle.sum() > 5 and body.sum() > handle.sum()
    assert np.array_equal(frame.object_mask("mug0"), handle | body)
    with pytest.raises(KeyError):
        frame.object_mask("teapot0")


def test_every_clutter_object_is_labelled():
    layout = clutter_scene("Mug", seed=5)
    env = make_env(layout)
    frame = Cameras(env, fast=True).render("birdview", rgb=False, depth=False)
    seen = {frame.object_names[i] for i in np.unique(frame.object_ids) if i}
    # From above nothing hides anything on a flat table (the arm may hide one).
    assert len(seen) >= len(layout.models) - 1
    assert seen <= set(layout.names)


def test_unknown_camera():
    env = make_env(single_object_scene("Box"))
    with pytest.raises(KeyError, match="cameras:"):
        Cameras(env).render("ceiling")


def test_control_steps_render_nothing_until_asked(mug_env):
    ctx = mug_env.sim._render_context_offscreen
    calls = []
    original = ctx.render
    ctx.render = lambda *a, **k: calls.append(1) or original(*a, **k)
    try:
        from affordkb.sim.skills import hold_action

        for _ in range(5):
            mug_env.step(hold_action(mug_env))
        assert calls == []
        Cameras(mug_env).render("agentview", depth=False, segmentation=False)
        assert len(calls) == 1
    finally:
        ctx.render = original
