"""The commanded grip force: friction holds the weight, torsional friction the torque of a grasp off the CoM."""

import numpy as np
import pytest

from affordkb.grasp.candidate import GraspCandidate
from affordkb.grasp.force import GRAVITY, GripKnowledge, commanded_grip_force, pad_share, required_grip_force, torque
from affordkb.kb.params import param


def _grasp(at, closing=(1.0, 0.0, 0.0)) -> GraspCandidate:
    at, x = np.asarray(at, float), np.asarray(closing, float)
    pose = np.eye(4)
    pose[:3, 0], pose[:3, 3] = x, at
    return GraspCandidate(0, "mug", "body", pose, 0.06, np.stack([at - 0.03 * x, at + 0.03 * x]),
                          np.stack([-x, x]), 1.0)


def test_gravity_turns_an_object_held_beside_its_centre_of_mass_not_one_hanging_under_the_axis():
    c = _grasp([0.0, 0.0, 0.1])  # closing along x
    assert torque(c, [0.5, 0.0, 0.1], 1.0, 2.0) == pytest.approx(0.0)  # on the axis, however far along it
    assert torque(c, [0.0, 0.0, 0.05], 1.0, 0.0) == pytest.approx(0.0)  # hangs under it
    assert torque(c, [0.0, 0.05, 0.1], 1.0, 0.0) == pytest.approx(GRAVITY * 0.05)  # beside it: a lever arm
    assert torque(c, [0.0, 0.0, 0.05], 1.0, 2.0) == pytest.approx(2.0 * 0.05)  # swung by an acceleration


def test_a_centre_of_mass_nearer_one_pad_loads_that_pad_more():
    c = _grasp([0.0, 0.0, 0.1])  # 6 cm wide
    assert pad_share(c, [0.0, 0.0, 0.05]) == pytest.approx(0.5)
    assert pad_share(c, [0.015, 0.0, 0.1]) == pytest.approx(0.75)
    assert pad_share(c, [0.2, 0.0, 0.1]) == 1.0  # far outside the pads: one pad holds it all
    even = required_grip_force(0.3, 0.5, 0.0, torsional=0.005, acceleration=0.0)
    uneven = required_grip_force(0.3, 0.5, 0.0, torsional=0.005, acceleration=0.0, share=0.75)
    assert uneven == pytest.approx(1.5 * even)


def test_friction_holds_the_weight_and_a_torque_needs_more():
    m, mu, mu_t = 0.3, 0.5, 0.005
    centred = required_grip_force(m, mu, 0.0, torsional=mu_t, acceleration=0.0)
    assert centred == pytest.approx(m * GRAVITY / (2 * mu))  # 2 mu F = m g
    off = [required_grip_force(m, mu, m * GRAVITY * r, torsional=mu_t, acceleration=0.0) for r in (0.01, 0.03, 0.06)]
    assert centred < off[0] < off[1] < off[2]
    assert off[2] == pytest.approx(m * GRAVITY * 0.06 / (2 * mu_t), rel=0.02)  # the torque dominates far off
    with pytest.raises(ValueError):
        required_grip_force(m, 0.0, 0.0, torsional=mu_t, acceleration=0.0)


def test_the_command_is_the_margin_over_the_need_within_the_hands_bounds():
    c = _grasp([0.0, 0.0, 0.1])
    light = commanded_grip_force(c, GripKnowledge(0.05, np.array([0.0, 0.0, 0.1]), 0.5))
    assert light == param("grip_force_min")
    heavy_far = commanded_grip_force(c, GripKnowledge(2.0, np.array([0.0, 0.1, 0.1]), 0.5))
    assert heavy_far == param("grip_force_max")
    com = np.array([0.0, 0.03, 0.1])
    a = param("grip_design_acceleration")
    need = required_grip_force(0.3, 0.5, torque(c, com, 0.3, a), torsional=param("pad_torsional_friction"),
                               acceleration=a, share=pad_share(c, com))
    assert commanded_grip_force(c, GripKnowledge(0.3, com, 0.5)) == pytest.approx(param("grip_force_margin") * need)
    assert commanded_grip_force(c, GripKnowledge(None, None, 0.5)) == param("grip_force")  # knows nothing
    assert commanded_grip_force(c, GripKnowledge(0.0, com, 0.5)) == param("grip_force")  # a hull that weighs nothing
