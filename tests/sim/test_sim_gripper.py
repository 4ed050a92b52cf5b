"""Grip force: the default servo squeezes by width; a force-limited grip squeezes as commanded."""

import numpy as np
import pytest

from affordkb.sim import measure
from affordkb.sim.env import make_env
from affordkb.sim.gripper import PhysicsGuard, finger_actuators, force_limited_grip, set_grip_force
from affordkb.sim.scene import single_object_scene
from affordkb.sim.skills import Skills, top_down


@pytest.fixture(scope="module")
def env():
    return make_env(single_object_scene("WineBottle", seed=0), has_offscreen_renderer=False)


def _neck_pick(env):
    env.reset()
    env.settle(10)
    d = env.layout.model("winebottle0").dims
    top = d["height"] + 0.02 + d["neck_height"]
    pos = env.object_pose("winebottle0")[0]
    out = Skills(env).pick("winebottle0", top_down(pos + [0, 0, top - 0.03], 0.0), lift_height=0.3)
    return out, measure.grip_force(env, "winebottle0")


def test_default_servo_squeezes_a_thin_neck_weakly(env):
    out, force = _neck_pick(env)
    assert out.ok, out
    # kp 1000 N/m x half the ~2.6 cm neck: about 12-14 N, well under the 20 N force range.
    assert 9 < force.mean < 16


@pytest.mark.parametrize("newtons", [10.0, 30.0])
def test_force_limited_grip_squeezes_as_commanded_and_is_restored(env, newtons):
    m = env.sim.model
    acts = finger_actuators(env)
    before = (m.actuator_gainprm[acts, 0].copy(), m.actuator_forcerange[acts].copy())
    with force_limited_grip(env, newtons):
        out, force = _neck_pick(env)
    assert out.ok, out
    assert force.left == pytest.approx(newtons, rel=0.1) and force.right == pytest.approx(newtons, rel=0.1)
    assert (m.actuator_gainprm[acts, 0] == before[0]).all() and (m.actuator_forcerange[acts] == before[1]).all()


def test_physics_guard_restores_contact_changes(env):
    m = env.sim.model
    saved = m.geom_friction.copy()
    with PhysicsGuard(env):
        m.geom_friction[:, 0] = 0.01
        set_grip_force(env, 50.0)
    assert (m.geom_friction == saved).all()
    with pytest.raises(ValueError):
        set_grip_force(env, 0.0)


def _pad_gap(env) -> float:
    m, d = env.sim.model, env.sim.data
    left, right = (m.geom_name2id(f"gripper0_right_finger{i}_pad_collision") for i in (1, 2))
    return float(np.linalg.norm(d.geom_xpos[left] - d.geom_xpos[right]))


def test_soft_variant_gives_way_under_the_grip_and_still_rests_still():
    gaps = {}
    for variant in ("", "soft"):
        env = make_env(single_object_scene("Box", seed=1, variant=variant), has_offscreen_renderer=False)
        env.settle(10)
        rest = env.object_pose("box0")[0]
        env.settle(10)
        assert np.linalg.norm(env.object_pose("box0")[0] - rest) < 0.0005
        pos = env.object_pose("box0")[0]
        height = env.layout.model("box0").facts.dimensions[2]
        assert Skills(env).pick("box0", top_down(pos + [0, 0, height - 0.025], 0.0), lift_height=0.15).ok
        gaps[variant] = _pad_gap(env)
    assert gaps["soft"] < gaps[""] - 0.003  # the soft box is squeezed by millimetres more
