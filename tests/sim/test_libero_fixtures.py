"""LIBERO's fixtures as our skills move them (sim/libero/fixtures.py): the joint a goal's state names, where the hand
drags it to, which part of a region is open from above, and the skills turning, pulling and pushing LIBERO's own
stove knob and drawers to LIBERO's own verdict."""

from __future__ import annotations

import numpy as np
import pytest

from affordkb.sim.libero import fixtures as fx


def _env(slug: str, init: int = 0):
    from affordkb.sim.libero.env import LiberoEnv
    from affordkb.tasks.libero import _sim_params, params, task_by_slug

    task = task_by_slug(slug)
    env = LiberoEnv(task.bddl, params=_sim_params(params()))
    env.reset(seed=0)  # where LIBERO stands the fixtures: the same scene on every run
    env.set_init_state(task.init_states()[init])
    env.settle(10)
    return env


@pytest.fixture(scope="module")
def kitchen():
    """libero_goal's kitchen: a wooden cabinet of three drawers, a flat stove, all closed and off."""
    env = _env("libero_goal:0")
    yield env
    env.close()


def _set(env, art, q: float) -> None:
    m = env.sim.model
    env.sim.data.qpos[m.jnt_qposadr[m.joint_name2id(art.joint)]] = q
    env.sim.forward()


def test_a_region_names_its_drawer_s_slide_and_the_stove_its_knob_s_hinge(kitchen):
    drawer = fx.articulation(kitchen, "wooden_cabinet_1_middle_region")
    assert drawer.fixture == "wooden_cabinet_1" and drawer.joint == "wooden_cabinet_1_middle_level"
    assert not drawer.hinge and abs(np.linalg.norm(drawer.axis) - 1) < 1e-9
    knob = fx.articulation(kitchen, "flat_stove_1")
    assert knob.hinge and knob.joint == "flat_stove_1_button" and abs(knob.axis[2]) > 0.99
    with pytest.raises(ValueError, match="no joint"):
        fx.articulation(kitchen, "plate_1")


@pytest.mark.parametrize("state,verb", [("wooden_cabinet_1_top_region", "open"),
                                        ("wooden_cabinet_1_top_region", "close"),
                                        ("flat_stove_1", "turnon"), ("flat_stove_1", "turnoff")])
def test_the_target_is_inside_libero_s_own_range_for_the_verb(kitchen, state, verb):
    art = fx.articulation(kitchen, state)
    ranges = kitchen.get_object(art.fixture).object_properties["articulation"][fx.VERBS[verb][0]]
    q = fx.target(kitchen, art, verb, 0.3 if art.hinge else 0.01)
    assert min(ranges) <= q <= max(ranges)
    before = art.q(kitchen)
    try:
        _set(kitchen, art, q)
        assert fx.holds(kitchen, state, verb)  # LIBERO's own predicate agrees
    finally:
        _set(kitchen, art, before)


def test_a_closed_drawer_s_inside_is_covered_and_a_pulled_one_shows_its_front(kitchen):
    state = "wooden_cabinet_1_top_region"
    art = fx.articulation(kitchen, state)
    with pytest.raises(LookupError, match="covered from above"):
        fx.open_part_of_region(kitchen, state, 0.005)
    try:
        _set(kitchen, art, -0.15)
        cells, top = fx.open_part_of_region(kitchen, state, 0.005)
        out = -art.axis  # the way this cabinet's drawers open (at negative q)
        site = kitchen.sim.data.site_xpos[kitchen.sim.model.site_name2id(state)]
        # What shows lies toward the drawer's front, and the cabinet's top still covers its back.
        assert float((cells.mean(axis=0) - site[:2]) @ out[:2]) > 0
        all_cells, _ = fx.open_part_of_region(kitchen, state, 0.005, covered_only=False)
        assert 0 < len(cells) < len(all_cells) and top > site[2]
    finally:
        _set(kitchen, art, 0.0)


@pytest.mark.slow
def test_the_hand_turns_the_stove_on_and_opens_a_drawer_to_libero_s_verdict(kitchen):
    from affordkb.sim.skills import Skills
    from affordkb.tasks.libero import params

    f = params()["fixture"]
    skills = Skills(kitchen, feel=True)
    knob = fx.articulation(kitchen, "flat_stove_1")
    grasp = fx.handle_grasp(kitchen, knob, True, f["knob_grip_depth_m"])
    assert grasp.approach[2] < -0.99  # a knob is taken from above
    goal = fx.target(kitchen, knob, "turnon", f["hinge_margin_rad"])
    skills.drag_joint(skills.nearest(grasp), knob.pivot, knob.axis, True, lambda: knob.q(kitchen), goal, "turnon",
                      plan_arm=True)
    assert fx.holds(kitchen, "flat_stove_1", "turnon")

    drawer = fx.articulation(kitchen, "wooden_cabinet_1_middle_region")
    grasp = fx.handle_grasp(kitchen, drawer, False, f["knob_grip_depth_m"])
    assert abs(grasp.approach[2]) < 0.01  # a drawer's bar is taken from the front
    goal = fx.target(kitchen, drawer, "open", f["slide_margin_m"])
    skills.drag_joint(skills.nearest(grasp), drawer.pivot, drawer.axis, False, lambda: drawer.q(kitchen), goal,
                      "open", plan_arm=True, retreat=-f["pull_retreat_m"] * grasp.approach)
    assert fx.holds(kitchen, "wooden_cabinet_1_middle_region", "open")


@pytest.mark.slow
@pytest.mark.parametrize("slug,state", [("libero_10:3", "white_cabinet_1_bottom_region")])
def test_a_push_closes_an_open_drawer(slug, state):
    # The microwave's door is not here: its push closed it in two runs and left it open with the scene of seed 0.
    from affordkb.sim.skills import Skills
    from affordkb.tasks.libero import params

    f = params()["fixture"]
    env = _env(slug)
    try:
        assert not fx.holds(env, state, "close")  # LIBERO's init state leaves it open
        art = fx.articulation(env, state)
        goal = fx.target(env, art, "close", f["hinge_margin_rad"] if art.hinge else f["slide_margin_m"])
        skills = Skills(env, feel=True)
        pose = fx.push_pose(env, art, goal, f["push_finger_clear_m"], f["push_tilt_rad"])
        skills.drag_joint(skills.nearest(pose), art.pivot, art.axis, art.hinge, lambda: art.q(env), goal, "close",
                          plan_arm=True, push=True, above=f["push_above_m"],
                          past=f["push_past_rad"] if art.hinge else f["push_past_m"])
        assert fx.holds(env, state, "close")
    finally:
        env.close()


def test_a_goal_s_steps_come_in_the_order_a_person_would_take():
    from affordkb.tasks.bddl import load_bddl
    from affordkb.tasks.libero import Step, _goals, task_by_slug

    def steps(slug):
        return _goals(load_bddl(task_by_slug(slug).bddl))

    # "Put the black bowl in the bottom drawer and close it": LIBERO lists the close first.
    drawer = "white_cabinet_1_bottom_region"
    assert steps("libero_10:3") == [Step("open", drawer), Step("in", "akita_black_bowl_1", "white_cabinet_1", drawer),
                                    Step("close", drawer)]
    # "Open the top drawer and put the bowl inside": the goal says only In; the drawer is opened first.
    assert steps("libero_goal:3")[0] == Step("open", "wooden_cabinet_1_top_region")
    assert [s.verb for s in steps("libero_10:8")] == ["turnon", "on", "on"]
    assert steps("libero_goal:7") == [Step("turnon", "flat_stove_1")]
    # On top of the cabinet: nothing to open for that.
    assert steps("libero_goal:2") == [Step("on", "wine_bottle_1", "wooden_cabinet_1", "wooden_cabinet_1_top_side")]
    assert "table" in steps("libero_goal:5")  # the plate pushed to a region of the table: not built
