"""Freeing one environment (close() or garbage collection) leaves another one's offscreen rendering intact.

GL object names belong to a context: robosuite freed a render context in whichever context was current, so
closing environment A while B's context was current deleted B's framebuffers, and B's next frame had no depth.
"""

import gc
import weakref

import numpy as np
import pytest

from affordkb.sim.camera import Cameras
from affordkb.sim.env import make_env
from affordkb.sim.scene import single_object_scene

SIZE = 64


@pytest.fixture(scope="module")
def other():
    """Environment B, the one that must keep rendering, and its first depth image."""
    env = make_env(single_object_scene("Mug", seed=2))
    cams = Cameras(env, width=SIZE, height=SIZE, fast=True)
    yield env, cams, cams.render("agentview", segmentation=False).depth
    env.close()


@pytest.mark.parametrize("how", ["close", "gc"])
def test_freeing_one_env_while_the_other_is_current(other, how):
    env_b, cams_b, before = other
    env_a = make_env(single_object_scene("Bottle", seed=1))
    Cameras(env_a, width=SIZE, height=SIZE).render("agentview", segmentation=False)
    cams_b.render("agentview", segmentation=False)  # B's context is the current one now
    if how == "close":
        env_a.close()
    else:  # the simulator and its render context hold each other: the cycle collector frees them
        context = weakref.ref(env_a.sim._render_context_offscreen)
        del env_a
        gc.collect()
        assert context() is None
    # B's context is still current: even a bare robosuite render (no make_current first) reads a real image.
    _rgb, raw = env_b.sim.render(width=SIZE, height=SIZE, camera_name="agentview", depth=True)
    assert np.all(np.isfinite(raw)) and 0.0 <= raw.min() and raw.max() <= 1.0
    after = cams_b.render("agentview", segmentation=False).depth
    np.testing.assert_array_equal(after, before)


def test_freeing_the_current_env(other):
    env_b, cams_b, before = other
    env_a = make_env(single_object_scene("Bottle", seed=1))
    Cameras(env_a, width=SIZE, height=SIZE).render("agentview", segmentation=False)  # A's context is current
    env_a.close()
    np.testing.assert_array_equal(cams_b.render("agentview", segmentation=False).depth, before)
