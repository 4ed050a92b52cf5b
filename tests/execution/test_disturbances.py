"""Disturbances as values: seeded noise and arm error, a push that needs one way to move, and their split."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from affordkb.execution.disturbances import ArmError, PoseNoise, Push, split
from affordkb.execution.monitor import compose


def test_pose_noise_has_the_given_spread_and_repeats_with_its_seed():
    pose = np.eye(4)
    pose[:3, 3] = (0.1, -0.2, 0.8)
    a = PoseNoise(0.01, 2.0, seed=3)
    xs = np.array([a.perturb(pose) for _ in range(2000)])
    assert np.std(xs[:, :3, 3] - pose[:3, 3], axis=0) == pytest.approx([0.01] * 3, rel=0.1)
    angles = [np.degrees(np.linalg.norm(Rotation.from_matrix(x[:3, :3]).as_rotvec())) for x in xs]
    # The norm of three N(0, 2 deg) components: a Maxwell distribution with mean 2 * sqrt(8 / pi).
    assert np.mean(angles) == pytest.approx(2.0 * np.sqrt(8 / np.pi), rel=0.1)
    b = PoseNoise(0.01, 2.0, seed=3)
    assert np.array_equal(PoseNoise(0.01, 2.0, seed=3).perturb(pose), b.perturb(pose))
    assert np.array_equal(pose[:3, 3], (0.1, -0.2, 0.8))  # the input is left alone


def test_arm_error_is_a_horizontal_offset_of_its_size():
    from affordkb.sim.skills import top_down

    e = ArmError(0.02, seed=5)
    assert np.linalg.norm(e.offset) == pytest.approx(0.02) and e.offset[2] == 0.0
    assert np.array_equal(e.offset, ArmError(0.02, seed=5).offset)
    assert not np.allclose(e.offset, ArmError(0.02, seed=6).offset)
    g = top_down((0.0, 0.1, 0.9))
    moved = ArmError(0.01, direction=(0, 0, 2)).apply(g)
    assert np.allclose(moved.pos, (0.0, 0.1, 0.91)) and np.array_equal(moved.rot, g.rot)


def test_push_takes_an_offset_or_a_velocity():
    with pytest.raises(ValueError, match="either an offset or a velocity"):
        Push("box0", 5)
    with pytest.raises(ValueError, match="either an offset or a velocity"):
        Push("box0", 5, offset=(0, 0.01, 0), velocity=(0, 0.1, 0))


def test_split_sorts_the_disturbances():
    noise, arm, push = PoseNoise(0.01), ArmError(0.01), Push("box0", 3, offset=(0.0, 0.01, 0.0))
    steps, n, a = split([push, noise, arm])
    assert steps == [push] and n is noise and a == [arm]
    with pytest.raises(ValueError, match="at most one PoseNoise"):
        split([noise, PoseNoise(0.02)])
    with pytest.raises(TypeError, match="not a disturbance"):
        split([42])


def test_compose_calls_every_callback_and_stops_if_any_asks():
    calls = []
    a = lambda sk, name: calls.append(("a", name))  # noqa: E731
    b = lambda sk, name: calls.append(("b", name)) or True  # noqa: E731
    assert compose(a, None, b)(None, "approach") is True
    assert calls == [("a", "approach"), ("b", "approach")]
    assert compose(a)(None, "lift") is False
