"""A perceived run reads nothing of the simulator's state outside the judge and the experimenter.

The environment of a ``Pipeline(perception="perceived")`` refuses every read of its object state, contacts and
fixture joints (:mod:`affordkb.sim.oracle`) unless the read happens outside the decisions (the judge measuring an
outcome, a disturbance moving an object). So a perceived pick that plans, executes under the monitor, replans after
a push and lifts is, by running at all, the proof that perception, the pose tracker and the gripper's feel made
every decision.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow

OBJ = "mug0"


@pytest.fixture(scope="module")
def perceived(engine):
    from affordkb.pipeline import Pipeline
    from affordkb.sim.builtin import builtin_scene

    layout, _target = builtin_scene("clutter", 0)
    p = Pipeline("clutter_perceived", engine=engine, encoder="lexical", layout=layout, target=OBJ)
    assert p.perception == "perceived" and p.poses == "tracker"  # the default
    yield p
    p.env.close()
    p.store.drop(p.scene)


def test_the_environment_refuses_state_reads_in_a_perceived_run(perceived):
    from affordkb.sim import measure
    from affordkb.sim.oracle import OracleRead, outside

    p = perceived
    p.reset()
    with pytest.raises(OracleRead, match="env.object_pose_matrix"):
        p.env.object_pose_matrix(OBJ)
    with pytest.raises(OracleRead, match="contact"):
        measure.grasp_held(p.env, OBJ)
    with outside("the judge"):
        assert p.env.object_pose_matrix(OBJ).shape == (4, 4)
    # The robot's own senses stay readable: the clock, the hand's pose, the fingers.
    from affordkb.sim.gripper import finger_force, finger_width
    from affordkb.sim.skills import Skills

    sk = Skills(p.env)
    assert sk.feel and sk.current_pose().pos.shape == (3,)
    assert finger_width(p.env) > 0.05 and finger_force(p.env) >= 0.0


def test_a_perceived_pick_plans_on_what_the_camera_saw_and_holds_the_mug(perceived):
    from affordkb.pose.source import TrackedPoses
    from affordkb.sim import measure
    from affordkb.sim.oracle import outside
    from affordkb.sim.poses import object_geometry

    p = perceived
    p.reset()
    graph = p.perceive(target=OBJ)
    assert graph.support is not None
    plan, target, _checker = p.plan("pick_and_place", OBJ, "full")
    assert plan.ranked, plan.reasons
    with outside("the judge"):
        truth = object_geometry(p.env, OBJ)
    # The planner's geometry is the perceived one: near the truth, not it.
    assert not np.allclose(target.com, truth.com)
    assert np.linalg.norm(target.com - truth.com) < 0.03
    r = p.execute(plan)
    assert r.success, r.log
    assert isinstance(p.monitors[0].poses, TrackedPoses)
    with outside("the judge"):
        assert measure.grasp_held(p.env, OBJ)


def test_a_perceived_pick_replans_when_a_neighbour_is_shoved_into_its_path(perceived):
    from affordkb.execution.disturbances import push_into_path

    p = perceived
    p.reset()
    p.perceive(target=OBJ)
    plan, _t, _c = p.plan("pick_and_place", OBJ, "full")
    push = push_into_path(p.env, OBJ, plan.best.pose, at_step=10, standoff=p.env.params.control.pregrasp_standoff)
    assert push is not None
    r = p.execute(plan, disturbances=[push])
    assert push.fired_at == 10
    assert r.triggers and r.triggers[0].neighbour == push.neighbour, r.log
    assert r.replans >= 1, r.log


def test_after_a_reset_the_tracker_starts_on_a_new_look_named_as_the_task_names_its_objects(perceived):
    """A new attempt after a reset: the scene graph of the attempt before is of another episode, so the tracker
    does not start on it, nor on the scene's definition: the robot looks again, and its detector names nothing,
    so the mug is found as the object the scene tells of (its region), and every track is of something seen."""
    p = perceived
    p.reset()
    before = p.perceive(target=OBJ)
    p.reset()
    tracked = p.tracked_poses()
    assert p.graph is not before
    assert set(tracked.trackers) == {o.name for o in p.graph.objects}
    assert OBJ in tracked.names
    assert all(d.name is None for d in p.detector().detect(p.frame))


def test_a_tracker_that_does_not_track_the_watched_object_starts_again_on_a_new_look(perceived):
    """A monitor needs a track of the object it watches: a tracker started on a look that missed it (the
    detector's noise drops a detection now and then) is made again on new looks, up to look_again more."""
    p = perceived
    p.reset()
    p.perceive(target=OBJ)
    first = p.tracked_poses()
    assert p.tracked_poses(need=OBJ) is first  # it tracks the mug: kept
    graph = p.graph
    again = p.tracked_poses(need="cup9")  # no such object: looked for again, then tracked without it
    assert again is not first and p.graph is not graph
    assert "cup9" not in again.trackers and OBJ in again.trackers


def test_a_perceived_bowl_is_held_by_its_wall(engine):
    """A bowl is wider than the open hand: filled in as a solid it has no grasp at all. Completed as the open
    vessel the KB says it is (perception.completion.vessel_wall), the hand closes on its wall and lifts it."""
    from affordkb.pipeline import Pipeline
    from affordkb.sim import measure
    from affordkb.sim.oracle import outside
    from affordkb.sim.scene import single_object_scene

    p = Pipeline("bowl_perceived", engine=engine, encoder="lexical", layout=single_object_scene("Bowl", seed=3),
                 target="bowl0")
    try:
        p.reset()
        p.perceive(target="bowl0")
        plan, target, _checker = p.plan("pick_and_place", "bowl0", "full")
        assert len(target.pieces["body"]) > 1  # a wall of segments, not one hull
        assert plan.ranked, plan.rejected
        r = p.execute(plan)
        assert r.success, r.log
        with outside("the judge"):
            assert measure.grasp_held(p.env, "bowl0")
    finally:
        if p.env is not None:
            p.env.close()
        p.store.drop(p.scene)
