"""Scene layouts: no initial interpenetration, clutter around a target, exact replay from a seed."""

import numpy as np
import pytest

from affordkb.sim import measure
from affordkb.sim.env import make_env
from affordkb.sim.scene import PlacementError, SceneBuilder, SceneLayout, clutter_scene


def _object_pairs_in_contact(env):
    labels = env.geom_labels
    d = env.sim.data
    pairs = set()
    for i in range(d.ncon):
        a, b = labels.get(d.contact[i].geom1), labels.get(d.contact[i].geom2)
        if a and b and a.object != b.object:
            pairs.add(tuple(sorted((a.object, b.object))))
    return pairs


@pytest.mark.parametrize("seed", [0, 1, 2, 3, 4])
def test_clutter_has_6_to_8_distractors_and_no_interpenetration(seed):
    layout = clutter_scene("Mug", seed=seed)
    assert layout.target == "mug0"
    assert 6 <= len(layout.models) - 1 <= 8
    env = make_env(layout, has_offscreen_renderer=False)
    env.sim.forward()
    assert _object_pairs_in_contact(env) == set()
    # Nothing starts below the table top either.
    for p in layout.placements:
        assert p.pos[2] >= layout.table_top


def test_same_seed_replays_exactly_and_another_seed_differs():
    a = make_env(clutter_scene("Mug", seed=7), has_offscreen_renderer=False)
    b = make_env(clutter_scene("Mug", seed=7), has_offscreen_renderer=False)
    c = clutter_scene("Mug", seed=8)
    assert np.array_equal(a.sim.data.qpos, b.sim.data.qpos)
    a.settle(10)
    b.settle(10)
    assert np.array_equal(a.sim.data.qpos, b.sim.data.qpos)
    # Reset restores the fixed initial state exactly, however the episode went.
    q0 = b.sim.data.qpos.copy()
    b.reset()
    b.settle(10)
    assert np.array_equal(b.sim.data.qpos, q0)
    assert [m.dims for m in c.models] != [m.dims for m in clutter_scene("Mug", seed=7).models]


def test_objects_inside_fixtures_and_containers():
    b = SceneBuilder(seed=2)
    b.add_fixture("Microwave", xy=(0.22, 0.15))
    b.add_fixture("Cabinet", xy=(0.2, -0.2))
    b.add("Basket", xy=(-0.14, 0.0), yaw=np.pi / 2)
    b.add("Butter", inside=("microwave0", "inside"))
    b.add("Box", inside=("cabinet0", "drawer"), dims={"height": 0.05})
    b.add("Can", inside=("basket0", "inside"), dims={"height": 0.1})
    env = make_env(b.build(), has_offscreen_renderer=False)
    env.settle(20)
    assert env.warnings() == {}
    assert measure.inside(env, "butter0", "microwave0")
    assert measure.inside(env, "box0", "cabinet0", "drawer")
    assert measure.inside(env, "can0", "basket0")
    assert not measure.inside(env, "can0", "microwave0")


def test_full_table_raises():
    b = SceneBuilder(seed=0)
    b.add("Book", xy=(0.0, 0.0), yaw=0.0)
    with pytest.raises(PlacementError):
        b.add("Book", xy=(0.01, 0.0), yaw=0.0)
    with pytest.raises(ValueError, match="fixture"):
        b.add("Microwave")
    with pytest.raises(KeyError, match="unknown table region"):
        b.add("Box", region="ceiling")


def test_tall_objects_never_start_under_the_hand():
    b = SceneBuilder(seed=0)
    with pytest.raises(PlacementError, match="arm"):
        b.add("WineBottle", xy=(-0.1, 0.0))
    b.add("Box", xy=(-0.1, 0.0))  # short things may
    for seed in range(10):
        layout = clutter_scene("Mug", seed=seed)
        env = make_env(layout, has_offscreen_renderer=False)
        env.sim.forward()
        grip = set(measure.gripper_geoms(env).tolist())
        d = env.sim.data
        touching_hand = [i for i in range(d.ncon) if d.contact[i].geom1 in grip or d.contact[i].geom2 in grip]
        assert touching_hand == [], f"seed {seed}"


def test_layout_json_round_trip_replays_exactly():
    b = SceneBuilder(seed=11, randomize=True)
    b.add_fixture("Microwave", xy=(0.22, 0.3))
    b.add("Butter", inside=("microwave0", "inside"))
    mug = b.add("Mug", region="center", variant="small")
    b.clutter(around=mug, count=6)
    layout = b.build()
    again = SceneLayout.from_json(layout.to_json())
    assert [m.facts for m in again.models] == [m.facts for m in layout.models]
    a = make_env(layout, has_offscreen_renderer=False)
    c = make_env(again, has_offscreen_renderer=False)
    a.settle(10)
    c.settle(10)
    assert np.array_equal(a.sim.data.qpos, c.sim.data.qpos)


def test_randomized_materials_stay_in_range_and_follow_the_seed():
    def frictions(seed):
        b = SceneBuilder(seed=seed, randomize=True)
        b.add("Box", xy=(0.0, 0.0))
        m = b.build().models[0]
        return m.friction_scale, m.density_scale, m.parts[0].material.friction

    f1, d1, mu1 = frictions(1)
    assert frictions(1) == (f1, d1, mu1)
    assert frictions(2) != (f1, d1, mu1)
    assert 0.8 <= f1 <= 1.2 and 0.85 <= d1 <= 1.15
    b = SceneBuilder(seed=1)  # without randomize nothing is scaled
    plain = b.add("Box", xy=(0.0, 0.0))
    assert b.build().model(plain).friction_scale == 1.0
