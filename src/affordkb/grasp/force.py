"""The grip force a grasp commands, from what the robot knows of the object, times a stated margin.

Two pads press with F each. With r the centre of mass's offset from the contacts' midpoint, x the closing axis and
w the grasp's width, the pads share the load m (g + a) unequally when the CoM lies off-centre along x: the nearer
pad carries the share 1/2 + |r . x| / w (capped at all of it). Gravity turns the object about the closing axis
by m g |(r x z) . x| (nothing when the CoM hangs under the axis), and an acceleration a across the axis by at most
m a |r_perp| (r_perp: r without its part along x); each pad resists half of that torque. The contact's friction
cone couples a pad's shear f and torque tau, (f / mu)^2 + (tau / mu_t)^2 <= F^2, so the least force is
F = sqrt((share m (g + a) / mu)^2 + (torque / (2 mu_t))^2). The robot knows m (perceived: the completed hull's
volume times the category's density), the CoM (perceived) and mu (its material's prior in kb/objects.ttl); mu_t
(its pads' torsional friction), the design acceleration a, the margin and the bounds are kb/params.ttl's. A grasp
whose CoM lies off its closing axis needs a firmer grip: that is what eq. 3's stability term buys.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from affordkb.grasp.candidate import GraspCandidate

GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class GripKnowledge:
    """What the robot knows of the object it grasps: mass (kg), centre of mass (world, m), friction prior."""

    mass: float | None
    centre_of_mass: np.ndarray | None
    friction: float | None


def _offset(c: GraspCandidate, com: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The centre of mass's offset from the contacts' midpoint, and the unit closing axis."""
    return np.asarray(com, dtype=float) - c.midpoint, c.closing / np.linalg.norm(c.closing)


def torque(c: GraspCandidate, com: np.ndarray, mass: float, acceleration: float) -> float:
    """The largest torque (N m) about ``c``'s closing axis that gravity and an ``acceleration`` across the axis put
    on an object of ``mass`` with its centre of mass at ``com`` (see the module)."""
    r, x = _offset(c, com)
    gravity = GRAVITY * abs(float(np.cross(r, (0.0, 0.0, 1.0)) @ x))
    across = acceleration * float(np.linalg.norm(r - (r @ x) * x))
    return mass * (gravity + across)


def pad_share(c: GraspCandidate, com: np.ndarray) -> float:
    """The share of the load the more loaded pad carries (1/2 with the CoM midway between the pads)."""
    r, x = _offset(c, com)
    return min(1.0, 0.5 + abs(float(r @ x)) / max(c.width, 1e-3))


def required_grip_force(mass: float, friction: float, torque_nm: float, *, torsional: float,
                        acceleration: float, share: float = 0.5) -> float:
    """The least force per pad (N) that holds ``mass`` through ``acceleration`` beyond gravity against a torque of
    ``torque_nm`` about the closing axis, the more loaded pad carrying ``share`` of the load (see the module)."""
    if mass <= 0 or friction <= 0 or torsional <= 0:
        raise ValueError(f"mass, friction and torsional friction must be positive, got {mass}, {friction}, "
                         f"{torsional}")
    return float(np.hypot(share * mass * (GRAVITY + acceleration) / friction, torque_nm / (2 * torsional)))


def commanded_grip_force(c: GraspCandidate, know: GripKnowledge) -> float:
    """The force (N per pad) to squeeze ``c`` with: the margin times the required force, within the bounds; the
    fixed ``grip_force`` when the robot knows no mass or friction of the object."""
    from affordkb.kb.params import param

    # A degenerate perceived hull can weigh nothing: that is not knowing the mass either.
    if not know.mass or know.mass <= 0 or not know.friction or know.friction <= 0 or know.centre_of_mass is None:
        return float(param("grip_force"))
    a = param("grip_design_acceleration")
    com = know.centre_of_mass
    need = required_grip_force(know.mass, know.friction, torque(c, com, know.mass, a),
                               torsional=param("pad_torsional_friction"), acceleration=a, share=pad_share(c, com))
    return float(np.clip(param("grip_force_margin") * need, param("grip_force_min"), param("grip_force_max")))
