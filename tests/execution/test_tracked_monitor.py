"""The execution monitor given the pose tracker instead of the simulator (Pipeline(poses="tracker")).

The monitor's object poses come from the camera: each object's track (a mesh reference exported once from its
model, anchors cut from its detections, ICP and the Kalman filter) is corrected on a frame every 0.1 s and
predicted in between. The tests assert what must hold: the pick succeeds, the tracks follow the objects, the
estimates reach the knowledge base, and a neighbour shoved into the path is seen by the camera and stops the pick.
"""

from __future__ import annotations

import numpy as np
import pytest

pytestmark = pytest.mark.slow

OBJ = "mug0"
AKB = "https://w3id.org/affordkb#"


@pytest.fixture(scope="module")
def tracked(engine):
    from affordkb.pipeline import Pipeline
    from affordkb.sim.builtin import builtin_scene

    layout, _target = builtin_scene("clutter", 0)
    p = Pipeline("clutter_tracked", engine=engine, encoder="lexical", perception="oracle", poses="tracker",
                 layout=layout, target=OBJ)
    yield p
    p.env.close()
    p.store.drop(p.scene)


def plan_pick(p):
    p.reset()
    p.perceive(target=OBJ)
    plan, _t, _c = p.plan("pick_and_place", OBJ, "full")
    assert plan.ranked
    return plan


def test_a_pick_monitored_on_tracked_poses_succeeds_and_writes_the_estimates(tracked):
    from affordkb.pose.source import TrackedPoses
    from affordkb.sim import measure

    p = tracked
    plan = plan_pick(p)
    before = {n: p.env.object_pose_matrix(n)[:3, 3].copy() for n in p.env.layout.names}
    r = p.execute(plan)
    assert r.success, r.log
    assert measure.grasp_held(p.env, OBJ)
    assert isinstance(p.monitors[0].poses, TrackedPoses)
    assert p.tracked.frames > 10  # corrected on frames through the pick, not once
    # The tracks follow the objects the hand did not move (the judge reads the simulator, after the fact): a
    # neighbour the fingers brushed moved while the hand hid it, which the tracker can only learn afterwards.
    for name in p.tracked.names:
        if name != OBJ and np.linalg.norm(p.env.object_pose_matrix(name)[:3, 3] - before[name]) < 0.01:
            err = np.linalg.norm(p.tracked.pose(name)[:3, 3] - p.env.object_pose_matrix(name)[:3, 3])
            # 4 cm: a thin screwdriver's track, gated on its last frames, ends 3.4 cm off at 6ca634f.
            assert err < 0.04, (name, err, p.tracked.statuses[name][-5:])
    # Each object's latest estimate is one akb:PoseEstimate node in the scene's graph, readable from Prolog.
    rows = p.engine.query(f"rdf(E, '{AKB}estimateOf', O), rdf(E, '{AKB}poseSource', S)",
                          scene=p.scene, limit=50).rows
    objects = sorted(str(row["O"]).split("#")[-1] for row in rows)
    assert OBJ in objects and len(objects) == len(set(objects)), objects
    assert all("tracker" in str(row["S"]) for row in rows), rows


def test_a_neighbour_shoved_into_the_path_is_seen_by_the_camera_and_stops_the_pick(tracked):
    from affordkb.execution.disturbances import push_into_path

    p = tracked
    plan = plan_pick(p)
    push = push_into_path(p.env, OBJ, plan.best.pose, at_step=10, standoff=p.env.params.control.pregrasp_standoff)
    assert push is not None
    r = p.execute(plan, disturbances=[push])
    assert push.fired_at == 10
    assert r.triggers and r.triggers[0].neighbour == push.neighbour, r.log
    assert r.triggers[0].step >= 10
    assert r.replans >= 1 and r.success, r.log
    # The shove was a jump the filter could not explain: its track restarted from the camera, not the simulator.
    assert "reinitialised" in p.tracked.statuses[push.neighbour] or "initialised" in \
        p.tracked.statuses[push.neighbour][1:], p.tracked.statuses[push.neighbour]
