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


# -- the registry ------------------------------------------------------------------------------------------------
def test_the_disturbances_register_themselves_by_name():
    import dataclasses

    from affordkb.execution.disturbances import DISTURBANCES

    assert list(DISTURBANCES) == ["noise", "push", "arm"]
    assert [DISTURBANCES[n] for n in ("noise", "push", "arm")] == [PoseNoise, Push, ArmError]
    for name, cls in DISTURBANCES.items():
        assert cls.name == name and cls.description and dataclasses.is_dataclass(cls.settings)


def test_a_missing_name_is_an_error_that_names_the_registered_ones():
    from affordkb.execution.disturbances import UnknownDisturbance, disturbance

    assert disturbance("push") is Push
    with pytest.raises(UnknownDisturbance, match="unknown disturbance 'wind'; disturbances: noise, push, arm"):
        disturbance("wind")
    assert issubclass(UnknownDisturbance, LookupError)  # the command line's user errors


def test_a_name_registers_once():
    from affordkb.execution.disturbances import DISTURBANCES, register_disturbance

    class Other:
        name = "noise"

    with pytest.raises(ValueError, match="registered twice"):
        register_disturbance(Other)
    assert DISTURBANCES["noise"] is PoseNoise


def test_settings_come_typed_for_every_registered_name_and_only_for_those():
    from affordkb.execution.disturbances import ArmSettings, NoiseSettings, PushSettings, disturbance_settings
    from affordkb.params_file import ParamsError

    raw = {"_why": "a comment", "noise": {"sigma_m": 0.01, "sigma_deg": 3.0}, "arm": {"offset_m": 0.008},
           "push": {"distance_m": 0.06, "step": [15, 45]}}
    assert disturbance_settings(raw, "f.json", "disturb") == {
        "noise": NoiseSettings(0.01, 3.0), "push": PushSettings(0.06, (15, 45)), "arm": ArmSettings(0.008)}
    with pytest.raises(ParamsError, match=r"f.json: unknown key 'disturb.wind'"):
        disturbance_settings({**raw, "wind": {}}, "f.json", "disturb")
    with pytest.raises(ParamsError, match=r"f.json: missing key 'disturb.arm'"):
        disturbance_settings({k: v for k, v in raw.items() if k != "arm"}, "f.json", "disturb")
    with pytest.raises(ParamsError, match=r"f.json: unknown key 'disturb.push.steps'"):
        disturbance_settings({**raw, "push": {"distance_m": 0.06, "steps": [15, 45]}}, "f.json", "disturb")


class _Objects:
    """What Push.for_trial reads of an environment: its objects, whether they move, and where they are."""

    def __init__(self, where: dict, fixed=()):
        from types import SimpleNamespace

        self.where = where
        self.objects = {n: SimpleNamespace(model=SimpleNamespace(movable=n not in fixed)) for n in where}

    def object_pose(self, name):
        return np.asarray(self.where[name], float), np.array([1.0, 0, 0, 0])


def test_each_disturbance_makes_itself_for_a_trial():
    from affordkb.execution.disturbances import ArmSettings, NoiseSettings, PushSettings, Situation

    env = _Objects({"mug0": (0.0, 0.0, 0.8), "box0": (0.1, 0.0, 0.8), "far0": (0.3, 0.3, 0.8)})
    at = Situation(env, "mug0", 7, np.random.default_rng(7))
    noise = PoseNoise.for_trial(NoiseSettings(0.01, 3.0), at)
    assert (noise.sigma_m, noise.sigma_deg, noise.seed) == (0.01, 3.0, 7)
    arm = ArmError.for_trial(ArmSettings(0.008), at)
    assert np.array_equal(arm.offset, ArmError(0.008, seed=7).offset)
    # Without a planned grasp: the nearest neighbour shoved toward the object, at a step drawn from the stream.
    push = Push.for_trial(PushSettings(0.06, (15, 45)), at)
    assert push.neighbour == "box0" and push.offset == pytest.approx((-0.06, 0.0, 0.0))
    assert push.at_step == int(np.random.default_rng(7).integers(15, 45))
    alone = Situation(_Objects({"mug0": (0.0, 0.0, 0.8), "shelf0": (0.1, 0, 0.8)}, fixed={"shelf0"}), "mug0", 7,
                      np.random.default_rng(7))
    assert Push.for_trial(PushSettings(0.06, (15, 45)), alone) is None  # nothing else moves
