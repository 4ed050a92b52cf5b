"""The planner end to end on simulated scenes: the knowledge picks the part, eq. 3 the place, FCL the path."""

from __future__ import annotations

import numpy as np
import pytest
from independent_check import meets as _meets

from affordkb.grasp.gripper import PandaHand
from affordkb.kb.namespace import AKB

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def pipelines(engine):
    from affordkb.pipeline import Pipeline

    made = {}

    def get(scene):
        if scene not in made:
            p = Pipeline(scene, engine=engine, encoder="lexical", perception="oracle")  # the planner on true models
            p.reset()
            p.perceive()
            made[scene] = p
        return made[scene]
    return get


# -- an independent check: triangle meshes (BVH) and hull containment, not the planner's swept Convex ----
def independent_hits(c, pipeline, approach=0.10, lift=0.30) -> set[str]:
    """The hand opened fully on the way in and closed on the way up, checked against every other object."""
    from affordkb.sim.poses import scene_geometries

    hand = PandaHand.load()
    closed = c.width + hand.clearance
    opened = hand.corners(c.pose, max(closed, hand.usable_opening))
    shut = hand.corners(c.pose, closed)
    moves = [np.vstack([a, a - approach * c.approach]) for a in opened]        # approach, fully open
    moves += [np.vstack([a, b]) for a, b in zip(opened, shut)]                # closing at the grasp
    moves += [np.vstack([b, b + [0, 0, lift]]) for b in shut]                 # lift
    hits = set()
    for name, g in scene_geometries(pipeline.env).items():
        if name == c.object:
            continue
        if any(_meets(m, piece) for m in moves for _p, piece in g.all_pieces):
            hits.add(name)
    if min(m[:, 2].min() for m in moves) < pipeline.layout.table_top:
        hits.add("table")
    return hits


def test_mug_for_pouring_is_grasped_by_the_handle(pipelines):
    p = pipelines("clutter")
    plan, _t, _c = p.plan("pouring", "mug0", "full")
    assert plan.ranked and {c.part for c in plan.ranked} == {"handle"}
    assert plan.grasp_parts == ["akb:mug0_handle"]
    for c in plan.ranked[:3]:
        assert independent_hits(c, p) == set(), c.id


def test_the_planner_checks_further_until_the_rules_accept_a_grasp(pipelines):
    """Collision checks go in the order the rules would rank the candidates, a few at a time, until enough are
    acceptable. With one check in the first round, the first two clear handle grasps vetoed (taken for something
    in the way) and the rest checked as needed, the plan still finds handle grasps, and none of the vetoed."""
    import dataclasses

    p = pipelines("clutter")
    vetoed = []

    def veto(c):
        if c.part == "handle" and len(vetoed) < 2:
            vetoed.append(c.id)
            return ["in the way"]
        return []

    before = p.planner.settings
    p.planner.settings = dataclasses.replace(before, first_checks=1)
    try:
        plan, _t, _c = p.plan("pouring", "mug0", "full", veto=veto)
    finally:
        p.planner.settings = before
    assert len(vetoed) == 2 and plan.ranked and {c.part for c in plan.ranked} == {"handle"}
    assert not {c.id for c in plan.ranked} & set(vetoed)
    assert all(plan.reasons[i] == "flagged(in the way)" for i in vetoed)
    checked = plan.candidates - plan.unchecked - plan.rejected.get("not_functional_part", 0)
    assert checked > 2


@pytest.mark.parametrize("scene, task, obj, method", [("clutter", "pouring", "mug0", "full"),
                                                      ("clutter", "pouring", "mug0", "geometry"),
                                                      ("bottle", "pick_and_place", "bottle0", "com")])
def test_the_best_grasps_are_those_of_checking_every_candidate(pipelines, scene, task, obj, method):
    """A plan checks only the candidates it needs, in the rules' rank order; its best grasps are still the best
    acceptable ones of all: the same as those of a plan given every candidate checked."""
    p = pipelines(scene)
    lazy, target, checker = p.plan(task, obj, method)
    every = p.planner.plan(scene, task, target, checker, method, candidates=p.planner.candidates(target, checker),
                           explain=False)
    k = p.planner.settings.accepted
    assert lazy.ranked and [c.id for c in lazy.ranked[:k]] == [c.id for c in every.ranked[:k]]
    assert lazy.unchecked > 0 or len(every.ranked) <= k  # it did skip checks
    assert "unchecked" not in lazy.rejected  # not turned down: never needed


@pytest.mark.parametrize("first, then", [("geometry", "com"), ("full", "geometry"), ("com", "full")])
def test_candidates_another_method_checked_first_change_no_choice(pipelines, first, then):
    """Shared candidates, some checked by another method's plan in its own order: the second plan checks on until
    no unchecked candidate could rank among its best, which are then those of checking every candidate."""
    p = pipelines("bottle")
    _plan, target, checker = p.plan("pick_and_place", "bottle0", "full")
    shared = p.planner.sample(target)
    p.planner.plan("bottle", "pick_and_place", target, checker, first, candidates=shared, explain=False)
    lazy = p.planner.plan("bottle", "pick_and_place", target, checker, then, candidates=shared, explain=False)
    every = p.planner.plan("bottle", "pick_and_place", target, checker, then,
                           candidates=p.planner.candidates(target, checker), explain=False)
    k = p.planner.settings.accepted
    assert lazy.ranked and [c.id for c in lazy.ranked[:k]] == [c.id for c in every.ranked[:k]]


def test_plan_settings_that_would_check_nothing_are_refused():
    from affordkb.grasp.planner import PlanSettings

    with pytest.raises(ValueError, match="first_checks must be at least 1"):
        PlanSettings(first_checks=0)
    with pytest.raises(ValueError, match="accepted must be at least 1"):
        PlanSettings(accepted=0)


def test_bottle_full_takes_the_body_near_the_centre_of_mass(pipelines):
    p = pipelines("bottle")
    full, _t, _c = p.plan("pick_and_place", "bottle0", "full")
    target, checker = _t, _c
    every = p.planner.candidates(target, checker)  # every candidate checked: each method ranks all it accepts
    geometry = p.planner.plan("bottle", "pick_and_place", target, checker, "geometry", candidates=every, explain=False)
    assert full.best.part == "body" and full.best.com_distance < 0.03
    assert all(c.part == "body" for c in full.ranked)
    assert "neck" in {c.part for c in geometry.ranked}  # geometry alone may take the neck
    assert all(c.s_stable <= full.best.s_stable + 1e-9 for c in full.ranked)
    for c in full.ranked[:3]:
        assert independent_hits(c, p) == set(), c.id


def test_knife_for_cutting_is_never_grasped_by_the_blade(pipelines):
    p = pipelines("knife")
    full, _t, _c = p.plan("cutting", "knife0", "full")
    assert full.ranked and all(c.part == "handle" for c in full.ranked)
    assert full.forbidden_parts == ["akb:knife0_blade"] and full.rejected.get("forbidden_part", 0) > 0
    # The sampler offers blade grasps; for the full method the knowledge turns every checked one down.
    blades = [i for i, why in full.reasons.items() if why.startswith("forbidden_part")]
    assert blades and all("knife0_blade" in full.reasons[i] for i in blades)
    assert "grasp_part" in full.explanation


def test_graspnet_rows(pipelines):
    p = pipelines("bottle")
    plan, _t, _c = p.plan("pick_and_place", "bottle0", "full")
    rows = plan.to_graspnet(object_id=3)
    assert rows.shape == (len(plan.ranked), 17) and np.all(rows[:, 16] == 3)
    r = rows[0, 4:13].reshape(3, 3)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-6)
    assert np.allclose(r[:, 0], plan.best.approach)  # graspnetAPI approaches along its x axis
    assert rows[0, 0] == pytest.approx(plan.best.s_stable) and rows[0, 1] == pytest.approx(plan.best.width)


def test_methods_share_one_code_path(pipelines):
    p = pipelines("bottle")
    target_plan, target, checker = p.plan("pick_and_place", "bottle0", "full")
    cands = p.planner.candidates(target, checker)
    plans = {m: p.planner.plan("bottle", "pick_and_place", target, checker, m, candidates=cands)
             for m in ("geometry", "collision", "com", "full")}
    ids = {m: {c.id for c in pl.ranked} for m, pl in plans.items()}
    assert ids["collision"] <= ids["geometry"] and ids["full"] <= ids["collision"]
    assert AKB.bottle0_body  # the knowledge names the part the methods disagree on


@pytest.mark.parametrize("scene, task, obj, part", [("clutter", "pouring", "mug0", "handle"),
                                                    ("bottle", "pick_and_place", "bottle0", "body")])
def test_executed_pick_succeeds(pipelines, scene, task, obj, part):
    p = pipelines(scene)
    p.reset()
    plan, _t, _c = p.plan(task, obj, "full")
    result = p.execute(plan)
    assert result.success, result.log
    assert result.part == part and result.lifted_cm > 20


def test_unknown_task_is_named(pipelines):
    p = pipelines("bottle")
    with pytest.raises(ValueError, match="unknown task 'jugling'.*akb:PouringTask"):
        p.plan("jugling", "bottle0", "full")
