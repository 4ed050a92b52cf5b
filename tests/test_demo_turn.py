"""The demo's mug walled in by its neighbours (the built-in clutter, seed 17: in the clutter's layouts the one
whose handle no grasp reaches where it stands) is turned before the grasp pouring needs: picked by its body, set
down turned where it stood, and its handle is graspable then. The turn is decided by rules/regrasp.pl and checked
by the planner; whether the handle grasp then holds is the demo's 50-seed report's to say, not this test's."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from affordkb.kb.namespace import AKB
from affordkb.sim.oracle import outside

pytestmark = pytest.mark.slow
POURING = str(AKB.PouringTask)


def _yaw_and_tilt(env, name):
    """The judge's reading of a simulated object: its heading about the vertical and how far it leans (deg)."""
    with outside("the test: the judge"):
        r = Rotation.from_matrix(env.object_pose_matrix(name)[:3, :3])
    up = r.apply([0.0, 0.0, 1.0])
    return float(np.degrees(r.as_euler("zyx")[0])), float(np.degrees(np.arccos(np.clip(up[2], -1, 1))))


def _where(env, name):
    with outside("the test: the judge"):
        return env.object_pose_matrix(name)[:2, 3].copy()


def test_a_walled_in_mug_is_turned_by_its_body_and_its_handle_is_graspable_then():
    from affordkb.pipeline import Pipeline
    from affordkb.regrasp import execute_turn, plan_turn

    p = Pipeline("clutter", seed=17, perception="perceived")
    p.reset()
    p.perceive()
    obj = p.find(str(AKB.Mug))
    p.perceive(target=obj, time_s=0.05)
    plan, _t, _c = p.plan(POURING, obj, "full")
    assert plan.best is None, "the layout's handle is not walled in any more: the test needs another layout"

    turn, why = plan_turn(p, POURING, obj, "full")
    assert turn is not None and turn.part == "body", why
    assert turn.predicted.best is not None and turn.predicted.best.part == "handle"
    assert "turn_first" in turn.explanation
    mug = p.env.true_name(obj)
    yaw0, _ = _yaw_and_tilt(p.env, mug)
    where0 = _where(p.env, mug)

    picked, down = execute_turn(p, turn)
    assert picked.success and picked.part == "body", picked.reason
    assert down is not None and down.ok, down and down.reason
    yaw1, tilt = _yaw_and_tilt(p.env, mug)
    turned = (yaw1 - yaw0 + 180.0) % 360.0 - 180.0
    assert tilt < 10.0, f"set down leaning {tilt:.0f} deg"
    assert abs(turned - np.degrees(turn.angle)) < 20.0, f"turned {turned:+.0f} deg, not {np.degrees(turn.angle):+.0f}"
    assert np.linalg.norm(_where(p.env, mug) - where0) < 0.05  # set down where it stood

    p.perceive()
    p.perceive(target=obj, time_s=float(p.env.sim.data.time))
    after, _t, _c = p.plan(POURING, obj, "full")
    assert after.best is not None and after.best.part == "handle"
