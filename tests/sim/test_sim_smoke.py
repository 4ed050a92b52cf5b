"""Every object model and fixture builds, settles on the table without MuJoCo warnings, and stays put."""

import numpy as np
import pytest

from affordkb.objects import categories, category
from affordkb.sim.env import make_env
from affordkb.sim.scene import single_object_scene
from affordkb.sim.skills import hold_action

SETTLE_STEPS = 10  # 0.5 s at 20 Hz
WATCH_STEPS = 20  # then 1 s more, over which nothing may move


def _quat_angle_deg(q1, q2) -> float:
    return float(np.degrees(2 * np.arccos(min(1.0, abs(float(np.dot(q1, q2)))))))


CASES = [(c, "") for c in categories()] + [
    ("Box", "small"), ("Mug", "small"), ("Knife", "small"), ("Bottle", "soft"), ("Box", "soft"), ("Can", "slippery"),
]


@pytest.mark.parametrize("cat,variant", CASES, ids=[f"{c}-{v}" if v else c for c, v in CASES])
def test_builds_settles_and_stays(cat, variant):
    fixture = category(cat).fixture
    # Fixtures stand back, clear of the arm's home pose.
    layout = single_object_scene(cat, seed=0, xy=(0.2, 0.0) if fixture else (0.0, 0.0), yaw=0.3, variant=variant)
    env = make_env(layout, has_offscreen_renderer=False)
    name = layout.models[0].name
    obj = env.objects[name]
    m, d = env.sim.model, env.sim.data

    # The compiled mass is the mass the KB is told.
    assert m.body_subtreemass[env.body_ids[name]] == pytest.approx(obj.model.facts.mass, rel=1e-6)

    start = env.object_pose(name)
    hold = hold_action(env)
    for _ in range(SETTLE_STEPS):
        env.step(hold)
    settled = env.object_pose(name)
    joints = {b.name: env.joint_position(name, b.name) for b in obj.model.bodies if b.joint is not None}
    for _ in range(WATCH_STEPS):
        env.step(hold)
    end = env.object_pose(name)

    assert env.warnings() == {}
    assert not np.any(np.isnan(d.qpos))
    assert np.linalg.norm(settled[0][:2] - start[0][:2]) < 0.002, "slid while settling"
    # Soft contacts give way on the table too, by a millimetre or two under the object's weight.
    assert settled[0][2] - layout.table_top > (-0.003 if variant == "soft" else -0.001), "sank into the table"
    assert np.linalg.norm(end[0] - settled[0]) < 0.0005, "drifted after settling"
    assert _quat_angle_deg(end[1], settled[1]) < 0.2, "rotated after settling"
    for body, q in joints.items():
        assert abs(q) < 0.01 and abs(env.joint_position(name, body) - q) < 0.002, f"{body} joint moved"
    # Moving parts of a fixture never rub on its shell (they are one welded model to MuJoCo).
    own = set(env.object_geom_ids[name].tolist())
    for i in range(d.ncon):
        c = d.contact[i]
        assert not (c.geom1 in own and c.geom2 in own), (m.geom(c.geom1).name, m.geom(c.geom2).name)
