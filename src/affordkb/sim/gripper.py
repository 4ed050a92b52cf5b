"""Gripper force settings and a guard that restores run-time physics changes between trials.

robosuite's Panda gripper is a position servo (kp 1000 N/m, force range +-20 N): its squeeze is about
1000 x half the object's width, so a thin neck or handle is held far more weakly than a body. For
grip-force comparisons, :func:`force_limited_grip` makes the servo stiff and caps it at a commanded
force, so every grasp squeezes with the same force (the real Franka Hand: 70 N continuous).
Contact and actuator parameters changed at run time persist across resets; :class:`PhysicsGuard`
puts them back.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

# Model arrays that experiments change at run time.
_FIELDS = (
    "geom_friction", "geom_condim", "geom_priority", "geom_solref", "geom_solimp", "body_mass",
    "body_inertia", "actuator_gainprm", "actuator_biasprm", "actuator_forcerange", "actuator_forcelimited",
    "dof_damping", "dof_frictionloss",
)


class PhysicsGuard:
    """Snapshots model parameters and restores them (use as a context manager or call restore())."""

    def __init__(self, env):
        self.env = env
        m = env.sim.model._model
        self._saved = {f: np.array(getattr(m, f), copy=True) for f in _FIELDS}

    def restore(self, forward: bool = True) -> None:
        """Puts the parameters back; ``forward``: then recompute the simulation's derived quantities from them."""
        m = self.env.sim.model._model
        for f, v in self._saved.items():
            getattr(m, f)[...] = v
        if forward:
            self.env.sim.forward()

    def __enter__(self) -> PhysicsGuard:
        return self

    def __exit__(self, *exc) -> None:
        self.restore()


def finger_actuators(env) -> np.ndarray:
    m = env.sim.model
    names = env.robots[0].gripper["right"].actuators
    return np.array([m.actuator_name2id(n) for n in names], dtype=int)


def finger_width(env) -> float:
    """The gap between the fingers (m), from their joints: the hand's own sense."""
    d = env.sim.data
    q = [float(d.get_joint_qpos(j)) for j in env.robots[0].gripper["right"].joints]
    return abs(q[0] - q[1])


def finger_force(env) -> float:
    """The fingers' mean actuator force (N): how hard the servos press, the hand's own sense."""
    return float(np.abs(env.sim.data.actuator_force[finger_actuators(env)]).mean())


def set_grip_force(env, newtons: float, stiffness: float = 1.0e4) -> None:
    """Turns the finger servos into a force-limited grip of ``newtons`` per finger.

    A stiff servo (``stiffness`` N/m, each finger driven toward closed) saturates at the force limit on any object
    wider than ``2 * newtons / stiffness`` (2 mm at 10 N, 14 mm at 70 N), so the squeeze no longer depends on the
    width; on a narrower one it presses ``stiffness`` times the finger's distance from closed.
    """
    if newtons <= 0:
        raise ValueError(f"grip force must be positive, got {newtons}")
    m = env.sim.model._model
    for a in finger_actuators(env):
        m.actuator_gainprm[a, 0] = stiffness
        m.actuator_biasprm[a, 1] = -stiffness
        m.actuator_forcerange[a] = (-newtons, newtons)
        m.actuator_forcelimited[a] = 1


@contextmanager
def force_limited_grip(env, newtons: float, stiffness: float = 1.0e4) -> Iterator[None]:
    """Within the block the grip squeezes with ``newtons``; the default servo is restored after."""
    guard = PhysicsGuard(env)
    set_grip_force(env, newtons, stiffness)
    try:
        yield
    finally:
        guard.restore()
