"""A task run's environment answers robosuite's reward and _check_success with the task's goal, under the guard."""

from __future__ import annotations

import importlib.util

import pytest

pytestmark = [pytest.mark.slow, pytest.mark.skipif(importlib.util.find_spec("robosuite") is None,
                                                    reason="needs the sim extra (robosuite, mujoco)")]


def test_a_perceived_trials_reward_is_its_goal(monkeypatch):
    from affordkb.sim.env import AffordEnv
    from affordkb.tasks.executor import WorkerContext, run_trial
    from affordkb.tasks.runner import Trial

    rewards: list[float] = []
    last: dict = {"steps": 0}
    reward, close, step = AffordEnv.reward, AffordEnv.close, AffordEnv.step

    def stepping(self, action):
        last["steps"] += 1  # robosuite's control steps (a joint-space reconfigure steps MuJoCo itself)
        return step(self, action)

    def recorded(self, action=None):
        rewards.append(reward(self, action))  # every control step's, as robosuite's step() computes it
        return rewards[-1]

    def closing(self):
        last.update(success=self._check_success(), reward=reward(self), perceived=self.perceived_run)
        return close(self)

    monkeypatch.setattr(AffordEnv, "reward", recorded)
    monkeypatch.setattr(AffordEnv, "close", closing)
    monkeypatch.setattr(AffordEnv, "step", stepping)
    row = run_trial(Trial("place_in_container", "full", 0, 11, perception="perceived"), WorkerContext())
    assert not row.get("error"), row["reason"]
    assert last["perceived"]  # the guard was on throughout: the judge read the simulator outside it
    assert last["success"] == all(row["goal"].values()) and last["reward"] == float(last["success"])
    assert len(rewards) == last["steps"] > 0 and row["steps"] > 0 and set(rewards) <= {0.0, 1.0}
    assert (1.0 in rewards) >= last["success"]  # a goal reached was rewarded on the step that reached it
