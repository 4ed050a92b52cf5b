"""The built-in suite: its tasks, their scenes on our table, replay by seed, and goal checks in the simulator."""

from __future__ import annotations

import dataclasses
import importlib.util

import pytest

from affordkb.tasks.bddl import And, Atom, Not, goal_atoms, known_tasks, parse_bddl
from affordkb.tasks.suite import CLUTTER, SUITE, load_task, resolve_tasks

HAVE_SIM = importlib.util.find_spec("robosuite") is not None and importlib.util.find_spec("mujoco") is not None
needs_sim = pytest.mark.skipif(not HAVE_SIM, reason="needs the sim extra (robosuite, mujoco)")

# The paper's Table IV rows, in its order; True marks the tasks where geometry-only grasping gets 0%.
PAPER_ROWS = [
    ("Put mug in microwave", True), ("Pick book to compartment", True), ("Bowl drawer to plate", False),
    ("Wine bottle on rack", False), ("Box and butter in basket", False), ("Bowl near cookie to plate", False),
    ("Cut (avoid blade grasp)", True), ("Place in container", False), ("Use tool (functional grasp)", True),
    ("Pick from clutter", True), ("Multi-object reasoning", True), ("Grasp soft deformables", False),
    ("Grasp slippery surfaces", True), ("Precision grasp (small parts)", True), ("Grasp novel object shape", False),
    ("Grasp tool by functional parts", True),
]


def test_suite_is_the_papers_table_iv():
    assert [(t.title, t.reasoning) for t in SUITE.values()] == PAPER_ROWS
    for t in SUITE.values():
        assert t.spec_path.is_file() and t.spec_path.stem == t.slug
        assert set(t.paper) == {"geom", "llm", "ours", "pick_wo", "place_wo", "pick_w", "place_w"}
        assert t.reasoning == (t.paper["geom"] == 0)  # the paper's reasoning rows are its 0% geometry rows
    assert SUITE["put_mug_in_microwave"].paper == {"geom": 0, "llm": 85, "ours": 100, "pick_wo": 100, "place_wo": 0,
                                                   "pick_w": 100, "place_w": 100}
    assert SUITE["grasp_soft_deformables"].paper["ours"] == 50


def test_every_task_loads_with_a_measurable_goal():
    for slug in SUITE:
        spec = load_task(slug)
        assert spec.obj_of_interest[0] in spec.objects, slug
        assert spec.task in known_tasks().values()
        for atom in goal_atoms(spec.goal):
            assert atom.predicate in ("on", "in", "open", "close"), (slug, atom)


def test_tasks_state_what_the_knowledge_must_do():
    """The affordance task, part constraints, variants and clutter each task carries (see the suite's README)."""
    got = {slug: (s.task, s.grasp_parts, s.variants, s.clutter) for slug in SUITE for s in [load_task(slug)]}
    assert got["cut_avoid_blade_grasp"][:2] == ("CuttingTask", {"knife_1": "Handle"})
    assert got["use_tool_functional_grasp"][:2] == ("HammeringTask", {"hammer_1": "Handle"})
    assert got["grasp_tool_by_functional_parts"][:2] == ("UsingToolTask", {"spatula_1": "Handle"})
    assert got["grasp_soft_deformables"][2] == {"butter_1": "soft"}
    assert got["grasp_slippery_surfaces"][2] == {"can_1": "slippery"}
    assert got["precision_grasp_small_parts"][2] == {"box_1": "small"}
    assert got["pick_from_clutter"][3] == {"mug_1": (6, 8)}
    mw = load_task("put_mug_in_microwave")
    assert mw.task == "InsertTask" and "close" in {a.predicate for a in mw.init}  # the door starts closed
    multi = load_task("multi_object_reasoning")
    assert len({a.args[0] for a in goal_atoms(multi.goal)}) == 2


def test_resolve_tasks():
    assert [t.slug for t in resolve_tasks("all")] == list(SUITE)
    assert [t.slug for t in resolve_tasks(["suite"])] == list(SUITE)
    assert [t.slug for t in resolve_tasks(["clutter"])] == [CLUTTER]
    assert [t.slug for t in resolve_tasks(["cut_avoid_blade_grasp,clutter"])] == ["cut_avoid_blade_grasp", CLUTTER]
    assert [t.slug for t in resolve_tasks(["cut_avoid_blade_grasp", "clutter", "cut_avoid_blade_grasp"])] == [
        "cut_avoid_blade_grasp", CLUTTER]
    with pytest.raises(KeyError, match="no suite task 'cut'; tasks: put_mug_in_microwave, .*groups: all, suite"):
        resolve_tasks(["cut"])
    with pytest.raises(KeyError, match="no task named"):
        resolve_tasks([])


# -- scenes (no simulator needed to lay them out) ------------------------------------------------------------------
@needs_sim
def test_same_seed_replays_and_seeds_differ():
    from affordkb.tasks.scenes import layout_from_spec

    for slug in SUITE:
        spec = load_task(slug)
        a, b, c = (layout_from_spec(spec, s) for s in (7, 7, 8))
        assert a.layout.to_json() == b.layout.to_json(), slug
        assert a.layout.to_json() != c.layout.to_json(), slug
        assert a.target == a.layout.target == spec.obj_of_interest[0]
        # Poses and sizes both vary with the seed.
        pa, pc = a.layout.placement(a.target), c.layout.placement(c.target)
        assert pa.pos != pc.pos, slug
        assert a.layout.model(a.target).dims != c.layout.model(c.target).dims, slug


@needs_sim
def test_placements_follow_init():
    from affordkb.tasks.scenes import layout_from_spec

    ts = layout_from_spec(load_task("bowl_drawer_to_plate"), 0)
    assert ts.layout.placement("bowl_1").support == "cabinet_1/drawer"
    x, y, _ = ts.layout.placement("plate_1").pos
    assert -0.14 <= x <= -0.06 and -0.28 <= y <= -0.20  # main_table_plate_region's range
    assert ts.names["cabinet_1_top_region"] == ("cabinet_1", "drawer")  # LIBERO's region name onto our drawer
    assert ts.names["main_table"] == "table"
    assert ts.resolve("main_table_plate_region") == ("table", None, pytest.approx((-0.10, -0.24)))
    assert ts.resolve("cabinet_1_top_region") == ("cabinet_1", "drawer", None)
    assert ts.resolve("plate_1") == ("plate_1", None, None)
    clutter = layout_from_spec(load_task(CLUTTER), 0).layout
    assert 6 <= len(clutter.models) - 2 <= 8  # the mug and the plate, and 6-8 distractors around the mug
    rack = layout_from_spec(load_task("wine_bottle_on_rack"), 0)
    assert rack.names["wine_rack_1_top_region"] == ("wine_rack_1", "slot1")


def _spec(objects: str, init: str, regions: str = "", goal: str = "(And (On a_1 main_table_r))") -> str:
    return f"""(define (problem t) (:domain robosuite)
  (:regions (r (:target main_table) (:ranges ((-0.05 -0.05 0.05 0.05)))) {regions})
  (:fixtures main_table - table) (:objects {objects}) (:obj_of_interest a_1)
  (:init {init})
  (:goal {goal}))"""


@needs_sim
def test_on_a_host_without_regions_stacks_on_its_top():
    from affordkb.objects.facts import object_facts
    from affordkb.tasks.scenes import layout_from_spec

    spec = parse_bddl(_spec("a_1 - mug b_1 - cookie_box", "(On b_1 main_table_r) (On a_1 b_1)"))
    ts = layout_from_spec(spec, 0)
    assert ts.names["a_1"] == "mug_1" and ts.names["b_1"] == "cookie_box_1"  # named after what we built
    lay = ts.layout
    top, box = lay.placement("mug_1"), lay.placement("cookie_box_1")
    assert top.support == "cookie_box_1" and top.pos[:2] == box.pos[:2]
    assert top.pos[2] == pytest.approx(box.pos[2] + object_facts(lay.model("cookie_box_1")).bbox_hi[2] + 0.002)


@needs_sim
def test_bad_scenes_are_refused_clearly():
    from affordkb.tasks.scenes import SceneError, layout_from_spec

    with pytest.raises(SceneError, match=r"unknown BDDL type 'flat_stove'; known: .*akita_black_bowl"):
        layout_from_spec(parse_bddl(_spec("a_1 - flat_stove", "(On a_1 main_table_r)")), 0)
    far = "(far (:target main_table) (:ranges ((0.5 0.0 0.6 0.1))))"
    with pytest.raises(SceneError, match=r"main_table_far range .* outside our table's reach x -0.22..0.22"):
        layout_from_spec(parse_bddl(_spec("a_1 - mug", "(On a_1 main_table_far)", far)), 0)
    with pytest.raises(SceneError, match=r"<string>:4: \(open m_1\): fixtures start closed"):
        layout_from_spec(parse_bddl(_spec("a_1 - mug m_1 - microwave", "(Open m_1)")), 0)
    slot = "(left_contain_region (:target c_1))"
    with pytest.raises(SceneError, match=r"c_1 \(Caddy\) has no region 'left_contain_region'; its regions: "
                                         r"\['compartment0', 'compartment1'\], or LIBERO's"):
        layout_from_spec(parse_bddl(_spec("a_1 - book c_1 - caddy", "(In a_1 c_1_left_contain_region)", slot)), 0)
    with pytest.raises(SceneError, match="on each other in a cycle"):
        layout_from_spec(parse_bddl(_spec("a_1 b_1 - plate", "(On a_1 b_1) (On b_1 a_1)")), 0)


@needs_sim
def test_libero_files_with_known_types_lay_out():
    """Our reader's specs of LIBERO files whose types and regions we map build on our table."""
    from affordkb.tasks.bddl import libero_files, load_bddl
    from affordkb.tasks.scenes import layout_from_spec

    try:
        files = {f.stem: f for f in libero_files()}
    except FileNotFoundError as e:
        pytest.skip(str(e))  # test_bddl.py's fixture fails in CI when the wheel is missing
    spec = load_bddl(files["LIVING_ROOM_SCENE1_put_both_the_alphabet_soup_and_the_cream_cheese_box_in_the_basket"])
    ts = layout_from_spec(spec, 0)
    cats = {m.name: m.category for m in ts.layout.models}
    assert {k: ts.names[k] for k in ("alphabet_soup_1", "cream_cheese_1", "basket_1", "living_room_table")} == {
        "alphabet_soup_1": "can_1", "cream_cheese_1": "box_1", "basket_1": "basket_1", "living_room_table": "table"}
    assert cats["can_1"] == "Can" and cats["box_1"] == "Box" and cats["basket_1"] == "Basket"
    assert ts.names["basket_1_contain_region"] == ("basket_1", "inside")
    assert ts.target == "can_1"


def test_sim_names_say_what_was_built():
    from affordkb.tasks.scenes import sim_names

    cats = {"main_table": "Table", "porcelain_mug_1": "Mug", "mug_1": "Mug", "akita_black_bowl_2": "Bowl",
            "thing": "CuttingBoard", "wine_bottle_1": "WineBottle"}
    assert sim_names(cats) == {"porcelain_mug_1": "mug_2", "mug_1": "mug_1", "akita_black_bowl_2": "bowl_2",
                               "thing": "cutting_board_1", "wine_bottle_1": "wine_bottle_1"}


# -- in the simulator ------------------------------------------------------------------------------------------------
def _solved(spec):
    """The spec with :init putting each goal object where the goal wants it."""
    moved = {a.args[0]: a for a in goal_atoms(spec.goal) if a.predicate in ("on", "in")}
    init = tuple(a for a in spec.init if a.args[0] not in moved)
    return dataclasses.replace(spec, init=init + tuple(moved.values()))


@pytest.mark.slow
@needs_sim
def test_every_task_builds_settles_and_starts_unsolved():
    import numpy as np

    from affordkb.sim.env import make_env
    from affordkb.tasks.goals import goal_atoms_status, goal_satisfied
    from affordkb.tasks.scenes import layout_from_spec

    for slug in SUITE:
        spec = load_task(slug)
        ts = layout_from_spec(spec, 0)
        env = make_env(ts.layout)
        try:
            env.settle()
            assert env.warnings() == {}, slug
            for p in ts.layout.placements:  # resting where placed: nothing fell, sank or was thrown
                moved = np.linalg.norm(env.object_pose(p.name)[0] - np.array(p.pos))
                assert moved < 0.02, (slug, p.name, moved)
            status = goal_atoms_status(env, spec, ts.names)
            assert set(status) == {str(a) for a in goal_atoms(spec.goal)}
            assert not any(status.values()), (slug, status)
            assert not goal_satisfied(env, spec, ts.names), slug
        finally:
            env.close()


# Solved variants whose goals hold once settled: In a fixture's closed region, In a container, On a board's
# region, On an object (LIBERO's 3 cm rule). Not all tasks: a host's random spot may lie > 3 cm off the
# plate's centre (On then fails, rightly), and things stacked on cylinders' floors sink a few mm in MuJoCo.
SOLVABLE = ["put_mug_in_microwave", "box_and_butter_in_basket", "cut_avoid_blade_grasp", "bowl_drawer_to_plate",
            "multi_object_reasoning", "grasp_tool_by_functional_parts"]


@pytest.mark.slow
@needs_sim
@pytest.mark.parametrize("slug", SOLVABLE)
def test_goal_check_sees_a_solved_scene(slug):
    from affordkb.sim.env import make_env
    from affordkb.tasks.goals import goal_atoms_status, goal_satisfied
    from affordkb.tasks.scenes import layout_from_spec

    spec = _solved(load_task(slug))
    ts = layout_from_spec(spec, 0)
    env = make_env(ts.layout)
    try:
        env.settle()
        assert all(goal_atoms_status(env, spec, ts.names).values()), slug
        assert goal_satisfied(env, spec, ts.names)
        if slug == "put_mug_in_microwave":  # Open/Close measured on the fixture's joint
            door = Atom("open", ("microwave_1",))
            closed = dataclasses.replace(spec, goal=And((Atom("close", ("microwave_1",)), Not(door))))
            assert goal_satisfied(env, closed, ts.names)
            env.set_joint_position("microwave_1", "door", 1.2)
            assert not goal_satisfied(env, closed, ts.names)
            assert goal_satisfied(env, dataclasses.replace(spec, goal=door), ts.names)
    finally:
        env.close()
