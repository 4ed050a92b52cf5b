"""The least grip force that holds an object: a measurement made after a pick, which is oracle knowledge.

The paper's claim that CoM-aware grasps need less grip force is about this number, not about the force a trial
commands (a force-limited grip squeezes with what it is told). From the state the pick left (the object held
and lifted), every probe runs on a copy of that state, squeezes with one force and runs the same test motion
(``params.json`` "holding": the squeeze settles, then a lift, a carry toward the robot and back, and short jerks
at full speed); the object holds when both finger pads still touch it at the end and it slipped no more than the
run's stable slip in the hand. A bisection over the force brackets the least that holds: between a floor and the
commanded force, or, when that did not hold, between it and the hand's peak force. The figure is the force the
servos pressed at that probe, which is less than the one asked for on a part too narrow for the servo to saturate
(sim.gripper.set_grip_force). The world is put back as the pick left it, so the trial goes on as if nothing had
been measured.

The figure depends on the contact model: condim, torsional friction and priority (``params.json`` "contact"),
which a report states beside it.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from affordkb.sim import measure
from affordkb.sim.gripper import PhysicsGuard, finger_force, set_grip_force
from affordkb.sim.oracle import outside
from affordkb.sim.skills import CLOSE, Skills


@dataclass(frozen=True)
class HoldingForce:
    """The least holding force of one grasp.

    ``least`` is the force (N per finger, the unit of ``grip_force``) the servos pressed at the smallest force
    asked that held: within ``tolerance`` of the largest asked that did not, or the floor (``params.json``
    "holding" ``low``) when that held. It is above ``commanded`` when that did not hold (``held_at_commanded``
    False), and None when even the most the hand pressed, ``reach`` (the peak force ``high`` asked, less on a
    narrow part), did not hold through the test motion.
    """

    least: float | None
    held_at_commanded: bool
    commanded: float
    reach: float
    tolerance: float
    probes: int
    seconds: float

    def row(self) -> dict:
        """The measurement as a trial row's plain JSON value."""
        return {"least": None if self.least is None else round(self.least, 3),
                "held_at_commanded": self.held_at_commanded, "commanded": self.commanded,
                "reach": round(self.reach, 3),
                "tolerance": self.tolerance, "probes": self.probes, "seconds": round(self.seconds, 2)}


class _Saved:
    """The state a pick left, kept untouched while probes run on copies of it: MuJoCo's data (every field, the
    derived ones too: a copy recomputed from the state would differ from them by the last step's integration), the
    grip's actuator settings, robosuite's episode clock and the gripper's speed-limited command (robosuite's Panda
    gripper integrates its action)."""

    def __init__(self, env) -> None:
        self.data = env.sim.data._data
        self.physics = PhysicsGuard(env)
        self.clock = (env.timestep, env.cur_time, env.done)
        self.gripper = {k: np.array(g.current_action, copy=True) for k, g in env.robots[0].gripper.items()}

    @contextmanager
    def probe(self, env) -> Iterator[None]:
        """Within the block the environment steps a copy of the saved data; after it, the saved state again."""
        env.sim.data._data = copy.copy(self.data)
        try:
            yield
        finally:
            env.sim.data._data = self.data
            self.physics.restore(forward=False)
            env.timestep, env.cur_time, env.done = self.clock
            for k, g in env.robots[0].gripper.items():
                g.current_action = self.gripper[k].copy()


def holds_through_motion(env, obj: str, force: float, *, max_slip_mm: float, max_slip_deg: float
                         ) -> tuple[bool, float]:
    """Squeezes ``obj`` (held now) with ``force`` N per finger and runs the test motion from here: whether it is
    still held at the end and slipped at most ``max_slip_mm`` / ``max_slip_deg`` in the hand, and the force the
    servos pressed once the squeeze settled. The caller restores the state after (this moves the arm)."""
    hp = env.params.holding
    set_grip_force(env, force)
    hook, env.step_hook = getattr(env, "step_hook", None), None
    skills = Skills(env, feel=False)
    skills.grip = CLOSE  # the hand is holding
    with outside("the judge: least holding force"):
        tracker = measure.SlipTracker(env, obj)
        skills.callback = lambda sk, name: (tracker.update(), False)[1]
        try:
            if not skills.close(obj).ok:  # the squeeze settles to the new force
                return False, finger_force(env)
            pressed = finger_force(env)
            up = skills.current_pose().shifted((0.0, 0.0, hp.lift))
            # Toward the robot's base (the world's -x): the carry stays within reach from anywhere on the table.
            path = [(up, None), (up.shifted((-hp.carry, 0.0, 0.0)), None), (up, None)]
            jerks = ((0, 0, hp.jerk), (0, 0, -hp.jerk), (0, hp.jerk, 0), (0, -hp.jerk, 0))
            path += [(up.shifted(d), 1.0) for d in jerks]
            for target, speed in path:
                if not skills.transport(target, obj, skill="hold", speed=speed).ok:
                    return False, pressed
            slip = tracker.result()
            held = measure.grasp_held(env, obj) and slip.max_mm <= max_slip_mm and slip.max_deg <= max_slip_deg
            return held, pressed
        finally:
            env.step_hook = hook


def least_holding_force(env, obj: str, commanded: float, *, max_slip_mm: float, max_slip_deg: float) -> HoldingForce:
    """Bisects for the least force that holds ``obj`` (held now, lifted) through the test motion, every probe from
    the state now (the grip set to squeeze with ``commanded``): below ``commanded`` when it holds, above it up to the
    hand's peak force when it does not. The state and the grip are restored before it returns."""
    hp = env.params.holding
    t0 = time.perf_counter()
    pressed: dict[float, float] = {}  # by the force asked, what the servos pressed
    with outside("the judge: least holding force"):
        saved = _Saved(env)

        def holds(force: float) -> bool:
            with saved.probe(env):
                held, pressed[force] = holds_through_motion(env, obj, force, max_slip_mm=max_slip_mm,
                                                            max_slip_deg=max_slip_deg)
            return held

        held = holds(commanded)
        if held:
            bracket = None if holds(hp.low) else (hp.low, commanded)
        else:
            bracket = (commanded, hp.high) if commanded < hp.high and holds(hp.high) else None
        if bracket is None:
            least = pressed[hp.low] if held else None
        else:
            lo, hi = bracket  # lo did not hold, hi did
            while hi - lo > hp.tolerance:
                mid = (lo + hi) / 2
                lo, hi = (lo, mid) if holds(mid) else (mid, hi)
            least = pressed[hi]
    reach = pressed[max(pressed)]
    return HoldingForce(least, held, commanded, reach, hp.tolerance, len(pressed), time.perf_counter() - t0)
