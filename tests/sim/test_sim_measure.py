"""Measurements: grasp check as robosuite's, collisions and displacement, LIBERO's goal predicates."""

import numpy as np
import pytest

from affordkb.sim import measure
from affordkb.sim.env import make_env
from affordkb.sim.scene import SceneBuilder
from affordkb.sim.skills import Skills, top_down


@pytest.fixture
def env():
    b = SceneBuilder(seed=3)
    b.add("Box", xy=(0.0, -0.12), yaw=0.0, dims={"height": 0.05})
    b.add("Book", xy=(0.02, 0.12), yaw=0.0)
    b.add("Can", xy=(0.12, -0.12), yaw=0.0)
    b.add_fixture("Microwave", xy=(0.2, 0.4))
    e = make_env(b.build(), has_offscreen_renderer=False)
    e.settle(10)
    return e


def _put(env, name, xyz):
    env.sim.data.set_joint_qpos(env.objects[name].free_joint, np.concatenate([xyz, [1, 0, 0, 0]]))
    env.sim.forward()


def test_grasp_held_agrees_with_robosuite(env):
    sk = Skills(env)
    pos = env.object_pose("box0")[0]
    grasp = top_down(pos + [0, 0, 0.025], 0.0)
    assert not measure.grasp_held(env, "box0")
    assert sk.pick("box0", grasp, lift_height=0.1).ok
    names = env.objects["box0"].contact_geoms
    assert measure.grasp_held(env, "box0") == env._check_grasp(env.gripper, names) is True
    assert not measure.grasp_held(env, "can0")


def test_on_follows_libero(env):
    book = env.object_pose("book0")[0]
    top = book[2] + env.objects["book0"].model.facts.dimensions[2]
    _put(env, "box0", [book[0], book[1], top + 0.002])
    env.settle(10)
    assert measure.on(env, "box0", "book0")
    assert not measure.on(env, "book0", "box0")  # the support must not be above
    assert measure.on(env, "book0", "table")
    # Still on the book, but 5 cm off its centre: LIBERO's 3 cm horizontal limit says no.
    _put(env, "box0", [book[0] + 0.05, book[1], top + 0.002])
    env.settle(10)
    assert measure.touching(env, "box0", "book0")
    assert not measure.on(env, "box0", "book0")


def test_open_and_close_by_joint_position(env):
    assert measure.is_closed(env, "microwave0") and not measure.is_open(env, "microwave0")
    env.set_joint_position("microwave0", "door", 0.4)
    assert not measure.is_closed(env, "microwave0") and not measure.is_open(env, "microwave0")
    env.set_joint_position("microwave0", "door", 1.2)
    assert measure.is_open(env, "microwave0")
    with pytest.raises(ValueError, match="no joint"):
        measure.is_open(env, "box0")


def test_sweeping_the_hand_through_a_can_is_a_collision_and_a_displacement(env):
    sk = Skills(env)
    monitor = measure.DisplacementMonitor(env, exclude=("box0",))
    can = env.object_pose("can0")[0]
    hits = set()

    def watch(s, name):
        hits.update((c.source, c.other) for c in measure.collisions(env, target="box0"))

    sk.callback = watch
    start = top_down([can[0] - 0.12, can[1], can[2] + 0.06])
    assert sk.move_to(start).ok
    sk.move_to(start.shifted((0.2, 0, 0)), pos_tol=0.05)
    assert ("gripper", "can0") in hits
    assert "can0" in monitor.displaced()
    assert "book0" not in monitor.displaced()


def test_no_collision_reported_for_the_target_while_holding_it(env):
    sk = Skills(env)
    pos = env.object_pose("box0")[0]
    assert sk.pick("box0", top_down(pos + [0, 0, 0.025], 0.0), lift_height=0.1).ok
    assert measure.collisions(env, target="box0", held="box0") == []


def test_unknown_object():
    with pytest.raises(KeyError, match="objects:"):
        b = SceneBuilder(seed=0)
        b.add("Box", xy=(0, 0))
        measure.touching(make_env(b.build(), has_offscreen_renderer=False), "box0", "teapot0")
