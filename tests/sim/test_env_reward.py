"""robosuite's reward and _check_success answer the task's goal (tasks.goals builds the test, sim judges it)."""

from __future__ import annotations

import numpy as np
import pytest

from affordkb.sim.env import make_env
from affordkb.sim.oracle import OracleRead
from affordkb.sim.skills import hold_action
from affordkb.tasks.bddl import parse_bddl
from affordkb.tasks.goals import goal_progress, goal_satisfied, goal_success
from affordkb.tasks.scenes import layout_from_spec

# Two objects start in regions s and t; the goal puts the mug in r and the bowl in u (regions of the table).
SPEC = """(define (problem reward) (:domain robosuite)
  (:regions (r (:target main_table) (:ranges ((-0.04 -0.20 0.0 -0.16))))
            (s (:target main_table) (:ranges ((0.10 -0.20 0.14 -0.16))))
            (t (:target main_table) (:ranges ((0.10 0.16 0.14 0.20))))
            (u (:target main_table) (:ranges ((-0.04 0.16 0.0 0.20)))))
  (:fixtures main_table - table) (:objects a_1 - mug b_1 - bowl) (:obj_of_interest a_1 b_1)
  (:init (On a_1 main_table_s) (On b_1 main_table_t))
  (:goal (And (On a_1 main_table_r) (On b_1 main_table_u))))"""


def _rollout(env, steps: int = 3) -> list[tuple[float, bool, dict]]:
    """A robosuite-style loop: the policy holds still; each step returns (obs, reward, done, info)."""
    out = []
    for _ in range(steps):
        _, reward, done, info = env.step(hold_action(env))
        out.append((reward, done, info))
    return out


def _put(env, ts, bddl_name: str, region: str) -> None:
    """The experimenter moves an object (as the simulator allows) to a region's centre, upright as it stood."""
    name = ts.names[bddl_name]
    x, y = ts.resolve(region)[2]
    joint = env.objects[name].free_joint
    qpos = np.array(env.sim.data.get_joint_qpos(joint), dtype=float)
    qpos[:2] = x, y
    env.sim.data.set_joint_qpos(joint, qpos)
    env.sim.data.set_joint_qvel(joint, np.zeros(6))
    env.sim.forward()


@pytest.fixture(scope="module")
def scene():
    spec = parse_bddl(SPEC)
    ts = layout_from_spec(spec, 0)
    env = make_env(ts.layout, has_offscreen_renderer=False)
    yield spec, ts, env
    env.close()


def test_reward_and_success_answer_the_goal_in_a_robosuite_loop(scene):
    spec, ts, env = scene
    env.reset()
    env.set_success(None)
    assert env.reward() == 0.0 and env._check_success() is False  # no task: no signal, as before
    env.set_success(goal_success(spec, ts.names), goal_progress(spec, ts.names))
    env.settle()
    env.perceived_run = True  # the guard is on: the judge reads the simulator outside the robot's decisions
    try:
        with pytest.raises(OracleRead):
            env.object_pose(ts.names["a_1"])  # the robot may not read it
        for reward, done, info in _rollout(env):
            assert reward == 0.0 and done is False and info == {}
        assert env._check_success() is False

        _put(env, ts, "a_1", "main_table_r")
        rewards = [r for r, _, _ in _rollout(env)]
        assert rewards == [0.0] * 3 and env._check_success() is False  # one of two: sparse reward still 0
        env.reward_shaping = True
        assert env.reward() == pytest.approx(0.5)  # shaped: half the goal's conjuncts hold
        env.reward_shaping = False

        _put(env, ts, "b_1", "main_table_u")
        rewards = [r for r, _, _ in _rollout(env)]
        assert rewards == [1.0] * 3 and env._check_success() is True
        env.reward_scale = 2.25  # robosuite's scaling: success earns reward_scale
        assert env.reward() == pytest.approx(2.25)
        env.reward_scale = 1.0
    finally:
        env.perceived_run = False
    assert goal_satisfied(env, spec, ts.names)  # the same judgement as the task runner's

    env.reset()  # the layout again: the task persists across resets and is unsolved
    assert env._check_success() is False and env.reward() == 0.0


def test_a_goal_that_cannot_be_measured_is_refused_before_any_step():
    spec = parse_bddl(SPEC.replace("(On b_1 main_table_u)", "(TurnOn b_1)"))
    with pytest.raises(ValueError, match=r"predicate 'turnon' cannot be measured"):
        goal_success(spec, {"a_1": "mug_1", "b_1": "bowl_1", "main_table_r": ("table", "r")})
