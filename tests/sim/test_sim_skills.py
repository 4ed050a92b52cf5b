"""Panda skills from ground-truth poses: picks, place, door and drawer, callbacks and failure reasons."""

import numpy as np
import pytest

from affordkb.sim import measure
from affordkb.sim.env import make_env
from affordkb.sim.scene import SceneBuilder, single_object_scene
from affordkb.sim.skills import Reason, Skills, grasp_pose, top_down


def _box_env(seed=1, yaw=0.4, xy=(0.0, 0.0)):
    env = make_env(single_object_scene("Box", seed=seed, xy=xy, yaw=yaw), has_offscreen_renderer=False)
    env.settle(10)
    return env


def _top_grasp(env, name, depth=0.025, yaw=None):
    pos, quat = env.object_pose(name)
    if yaw is None:
        yaw = 2 * np.arctan2(quat[3], quat[0])  # fingers close along the object's y axis
    height = env.objects[name].model.facts.dimensions[2]
    return top_down(pos + [0, 0, height - depth], yaw)


@pytest.mark.parametrize("seed,yaw", [(1, 0.4), (2, -1.1)])
def test_top_down_pick_of_a_box(seed, yaw):
    env = _box_env(seed, yaw)
    z0 = env.object_pose("box0")[0][2]
    out = Skills(env).pick("box0", _top_grasp(env, "box0"))
    assert out.ok, out
    assert measure.grasp_held(env, "box0")
    assert env.object_pose("box0")[0][2] - z0 > 0.25
    slip = out.detail["slip"]
    assert slip.max_mm < 3 and slip.max_deg < 2
    force = measure.grip_force(env, "box0")
    assert 15 < force.left < 25 and 15 < force.right < 25  # the Panda servo's +-20 N force range


def test_pick_of_the_mug_by_its_body():
    env = make_env(single_object_scene("Mug", seed=3, xy=(0.03, -0.04), yaw=0.9), has_offscreen_renderer=False)
    env.settle(10)
    # Fingers close across the body, perpendicular to the handle (the mug's x axis).
    out = Skills(env).pick("mug0", _top_grasp(env, "mug0", depth=0.02))
    assert out.ok, out
    left, right = measure.pad_geoms(env)
    body = np.array([env.sim.model.geom_name2id(g) for g in env.objects["mug0"].part_geoms("body")])
    assert measure.in_contact(env, left, body) and measure.in_contact(env, right, body)
    assert env.object_pose("mug0")[0][2] > 1.0


def test_grasping_air_fails_with_a_reason():
    env = _box_env()
    grasp = _top_grasp(env, "box0").shifted((0.15, 0.0, 0.0))
    out = Skills(env).pick("box0", grasp)
    assert not out.ok
    assert out.reason is Reason.NO_GRASP and out.detail["failed"] == "close"


def test_place_on_a_book_makes_on_true():
    b = SceneBuilder(seed=4)
    b.add("Box", xy=(0.0, -0.12), yaw=0.0, dims={"height": 0.05})
    b.add("Book", xy=(0.02, 0.12), yaw=0.0)
    env = make_env(b.build(), has_offscreen_renderer=False)
    env.settle(10)
    sk = Skills(env)
    grasp = _top_grasp(env, "box0")
    assert sk.pick("box0", grasp, lift_height=0.15).ok
    book = env.object_pose("book0")[0]
    book_top = book[2] + env.objects["book0"].model.facts.dimensions[2]
    # The gripper goes where it held the box, shifted to over the book's centre.
    target = top_down([book[0], book[1], book_top + (grasp.pos[2] - env.layout.table_top) + 0.005])
    out = sk.place(target, "box0")
    assert out.ok, out
    sk.retreat()
    env.settle(5)
    assert measure.on(env, "box0", "book0")
    assert not measure.on(env, "book0", "box0")
    assert not measure.grasp_held(env, "box0")


@pytest.mark.parametrize("seed,xy", [(0, (0.17, 0.08)), (4, (0.22, 0.15))])
def test_microwave_door_opens_and_closes(seed, xy):
    b = SceneBuilder(seed=seed)
    b.add_fixture("Microwave", xy=xy)
    env = make_env(b.build(), has_offscreen_renderer=False)
    env.settle(5)
    sk = Skills(env)
    assert measure.is_closed(env, "microwave0")
    out = sk.open_door("microwave0")
    assert out.ok, out
    assert measure.is_open(env, "microwave0") and not measure.is_closed(env, "microwave0")
    out = sk.close_door("microwave0")
    assert out.ok, out
    assert measure.is_closed(env, "microwave0")
    assert env.warnings() == {}


def test_drawer_opens_and_closes():
    b = SceneBuilder(seed=1)
    b.add_fixture("Cabinet", xy=(0.2, -0.1))
    env = make_env(b.build(), has_offscreen_renderer=False)
    env.settle(5)
    sk = Skills(env)
    out = sk.open_drawer("cabinet0", 0.15)
    assert out.ok, out
    assert measure.is_open(env, "cabinet0")
    assert env.joint_position("cabinet0", "drawer") == pytest.approx(0.15, abs=0.02)
    assert sk.close_drawer("cabinet0").ok
    assert measure.is_closed(env, "cabinet0")


def test_callback_runs_every_control_step_and_can_stop_a_skill():
    env = _box_env()
    calls = []
    sk = Skills(env, callback=lambda s, name: calls.append((s.steps, name)))
    out = sk.pregrasp(_top_grasp(env, "box0"))
    assert out.ok
    assert [c[0] for c in calls] == list(range(1, sk.steps + 1))
    assert {c[1] for c in calls} == {"pregrasp"}

    stop_after = sk.steps + 3
    sk.callback = lambda s, name: s.steps >= stop_after
    out = sk.lift(None, 0.2)
    assert out.reason is Reason.ABORTED and sk.steps == stop_after


def test_pick_of_the_mug_by_its_handle_swings_unless_the_grip_is_firm():
    """DESIGN.md's claim: the servo squeezes a 1 cm handle with ~5 N and the mug swings; 40 N holds."""
    from affordkb.sim.gripper import force_limited_grip

    results = {}
    for newtons in (None, 40.0):
        env = make_env(single_object_scene("Mug", seed=0, xy=(0.05, 0.05), yaw=np.pi), has_offscreen_renderer=False)
        env.settle(10)
        bar = env.sim.model.geom_name2id(env.objects["mug0"].part_geoms("handle")[2])  # the outer, vertical bar
        # Top-down on the outer bar, fingers closing across the handle's plane (the mug's y axis).
        grasp = top_down(env.sim.data.geom_xpos[bar].copy(), np.pi)
        sk = Skills(env)
        if newtons is None:
            out = sk.pick("mug0", grasp)
        else:
            with force_limited_grip(env, newtons):
                out = sk.pick("mug0", grasp)
        results[newtons] = out
    firm, weak = results[40.0], results[None]
    assert firm.ok, firm
    assert firm.detail["slip"].max_deg < 5
    assert (not weak.ok) or weak.detail["slip"].max_deg > 20


def test_reconfiguring_the_arm_reaches_a_tilted_hand_osc_alone_cannot():
    env = make_env(single_object_scene("Box", seed=0, xy=(0.15, 0.3)), has_offscreen_renderer=False)
    target = grasp_pose([0.0, 0.0, 0.95], (np.sin(np.pi / 4), 0, -np.cos(np.pi / 4)), (0, 1, 0))
    assert Skills(env).move_to(target, hold_steps=40).reason is Reason.UNREACHED  # joint 6 limit
    env.reset()
    sk = Skills(env)
    assert sk.reconfigure(target).ok
    assert sk.move_to(target.shifted((0.05, 0, 0))).ok
    assert env.warnings() == {}


def test_put_a_box_into_a_basket():
    b = SceneBuilder(seed=6)
    b.add("Box", xy=(0.0, -0.15), yaw=0.0, dims={"height": 0.05})
    b.add("Basket", xy=(0.05, 0.15), yaw=np.pi / 2, dims={"height": 0.06})
    env = make_env(b.build(), has_offscreen_renderer=False)
    env.settle(10)
    sk = Skills(env)
    assert sk.pick("box0", _top_grasp(env, "box0"), lift_height=0.2).ok
    out = sk.put_in("box0", "basket0")
    assert out.ok, out
    sk.retreat()
    env.settle(10)
    assert measure.inside(env, "box0", "basket0")
    assert not measure.grasp_held(env, "box0")
