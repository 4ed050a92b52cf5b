"""The "deformable" variant: a MuJoCo flexcomp soft block that settles, squashes under the Panda's grip and recovers."""

import numpy as np
import pytest

from affordkb.objects import make_object
from affordkb.sim.env import make_env
from affordkb.sim.scene import single_object_scene
from affordkb.sim.skills import Skills, top_down

SPONGE = {"length": 0.06, "width": 0.05, "height": 0.035}  # a kitchen sponge, taken as a soft Butter-like block


def _env(variant):
    env = make_env(single_object_scene("Butter", dims=SPONGE, variant=variant), has_offscreen_renderer=False)
    env.settle(10)
    return env


def _verts(env) -> np.ndarray:
    return env.sim.data._data.flexvert_xpos.copy()


def _radius(env) -> float:
    return float(env.sim.model._model.flex_radius[0])


def _extent(env) -> np.ndarray:
    """Outer extent (x, y, z) of the flex: its vertex spread plus the vertex radius on both sides."""
    return np.ptp(_verts(env), axis=0) + 2 * _radius(env)


def _extent_across_jaws(env, centre_x: float) -> float:
    """Outer y extent of the vertices in the middle of the block, where the pads press (object yaw 0)."""
    v = _verts(env)
    mid = np.abs(v[:, 0] - centre_x) < 0.015
    return float(np.ptp(v[mid, 1]) + 2 * _radius(env))


def _pad_gap(env) -> float:
    d = env.sim.data._data
    g = env.gripper.important_geoms
    left = env.sim.model.geom_name2id(g["left_fingerpad"][0])
    right = env.sim.model.geom_name2id(g["right_fingerpad"][0])
    return float(abs(d.geom_xpos[left][1] - d.geom_xpos[right][1]))


def _grasp(env):
    pos, _ = env.object_pose("butter0")
    return top_down(pos + [0, 0, SPONGE["height"] - 0.02], 0.0)  # fingers close along the block's y axis


def test_deformable_variant_keeps_the_kb_facts_of_its_box():
    rigid = make_object("Butter", dims=SPONGE)
    soft = make_object("Butter", dims=SPONGE, variant="deformable")
    f = soft.facts
    assert soft.variant == "deformable"
    assert f.category == "Butter" and f.parts == (("body", "Body"),)
    assert f.dimensions == pytest.approx((0.06, 0.05, 0.035))
    assert f.mass == pytest.approx(rigid.facts.mass) and f.com == pytest.approx(rigid.facts.com)
    with pytest.raises(ValueError, match="one box"):
        make_object("Mug", variant="deformable")


@pytest.mark.slow
def test_deformable_block_settles_on_the_table_without_drift():
    env = _env("deformable")
    m = env.sim.model._model
    assert m.nflex == 1 and m.flex_dim[0] == 3
    body = env.sim.model.body_name2id(env.objects["butter0"].root_body)
    assert m.body_subtreemass[body] == pytest.approx(env.objects["butter0"].model.facts.mass, rel=1e-6)
    assert env.objects["butter0"].part_geoms("body") == []  # a flex, not geoms
    env.settle(100)
    p0 = env.object_pose("butter0")[0]
    env.settle(200)
    p1 = env.object_pose("butter0")[0]
    assert np.linalg.norm(p1 - p0) < 1e-3
    top = env.layout.table_top
    assert _verts(env)[:, 2].min() - _radius(env) > top - 0.002  # resting on the table, not sunk into it
    assert _extent(env) == pytest.approx([0.06, 0.05, 0.035], abs=0.002)  # barely sags under its weight
    assert env.warnings() == {}


@pytest.mark.slow
def test_the_grip_squashes_the_deformable_block_but_not_a_rigid_one():
    gaps = {}
    for variant in ("deformable", ""):
        env = _env(variant)
        sk = Skills(env)
        g = _grasp(env)
        assert sk.pregrasp(g).ok and sk.approach(g).ok
        cx = env.object_pose("butter0")[0][0]
        if variant:
            before = _extent_across_jaws(env, cx)
            assert before == pytest.approx(SPONGE["width"], abs=0.002)
        assert sk.close(None).ok
        gaps[variant] = _pad_gap(env)
        if variant:
            squeezed = _extent_across_jaws(env, cx)
            assert before - squeezed > 0.003, (before, squeezed)
            assert sk.release().ok
            env.settle(50)
            assert _extent_across_jaws(env, cx) == pytest.approx(before, abs=0.002)  # elastic: it springs back
        assert env.warnings() == {}
    # The pads close further on the soft block than on a rigid box of the same size.
    assert gaps[""] - gaps["deformable"] > 0.003, gaps
