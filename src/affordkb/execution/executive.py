"""The executive: pick with the ranked grasps under the execution monitor, and on a trigger rise to a safe
height, perceive again, plan again and go on; carry the held object the same way.

It acts through the public methods of :class:`~affordkb.sim.skills.Skills` and is given what it needs of
the rest: how to reset the scene, perceive it, plan a grasp and make a monitor (``Pipeline`` gives its own).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from affordkb.execution.monitor import ExecutionMonitor, compose
from affordkb.execution.params import monitor_params
from affordkb.grasp.plan import GraspPlan
from affordkb.perception.scene_graph import SceneGraph

logger = logging.getLogger(__name__)


@dataclass
class Execution:
    """What happened when the Panda executed a plan.

    ``part`` is the part the finger pads touch in the simulation when the grasp holds (the plan's label
    when no pad touches a part geom); ``planned_part`` is the plan's label. ``replans`` counts the
    monitor's triggers that led to a new plan; ``triggers`` holds them all (execution.monitor.Trigger).
    """

    success: bool
    attempts: int
    grasp_id: int | None
    part: str | None
    reason: str
    slip_mm: float | None = None
    slip_deg: float | None = None
    grip_force: float | None = None
    lifted_cm: float | None = None
    log: list[str] = field(default_factory=list)
    replans: int = 0
    triggers: list = field(default_factory=list)
    planned_part: str | None = None
    kb_seconds: float = 0.0  # in the store and the rules, over every monitored control step
    steps: int = 0  # control steps, over every attempt
    commanded_force: float | None = None  # N per pad, what the grip was told to squeeze with (grasp.force)
    grasp_pose: np.ndarray | None = None  # 4x4, the planned grasp that held (a replan's, after one)


class Executive:
    """Executes grasp plans and carries in one simulated scene.

    Args:
        env: The environment the skills act in (:class:`~affordkb.sim.env.AffordEnv`).
        reset: Resets the scene to its initial state and lets it settle (before another attempt).
        perceive: ``perceive(target=, time_s=, held=) -> SceneGraph``: look again and write the graph.
        plan: ``plan(task, obj, method, veto=) -> (GraspPlan, target geometry, collision checker)``.
        monitor: ``monitor(obj, noise=, allow=) -> ExecutionMonitor`` for the object picked or carried.
        table_top: Height of the table's top face (m).
        grip: ``grip(obj, candidate) -> N``: the force to squeeze a grasp with (default: kb/params.ttl grip_force).

    Attributes:
        skills: The live Skills after :meth:`execute` (the object held), for :meth:`carry` and the caller.
        monitors: The execution monitors of the last execute and the carries since.
    """

    def __init__(self, env, *, reset: Callable[[], None], perceive: Callable[..., SceneGraph],
                 plan: Callable[..., tuple], monitor: Callable[..., ExecutionMonitor], table_top: float,
                 grip: Callable[..., float] | None = None) -> None:
        self.env = env
        self.reset = reset
        self.perceive = perceive
        self.plan = plan
        self.monitor = monitor
        self.table_top = table_top
        self.grip = grip
        self.skills = None
        self.monitors: list[ExecutionMonitor] = []

    def execute(self, plan: GraspPlan, attempts: int = 5, callback=None, monitor: bool = True, prepare=None,
                max_replans: int = 3, disturbances=()) -> Execution:
        """Pick with the ranked grasps in turn: an unreachable or failed grasp resets the scene and tries the
        next one (at most `attempts`). See :meth:`affordkb.pipeline.Pipeline.execute`."""
        from affordkb.execution.disturbances import split
        from affordkb.sim.skills import Skills

        log: list[str] = []
        self.monitors = []
        if not plan.ranked:
            return Execution(False, 0, None, None, "no acceptable grasp", log=["no acceptable grasp to execute"])
        steps_cb, noise, arm = split(disturbances)
        last, total_replans, triggers, steps = "no attempt", 0, [], 0
        for i, c in enumerate(plan.ranked[:attempts], 1):
            if i > 1:
                self.reset()
            for d in steps_cb:  # a push belongs to the attempt: each attempt (and each execute) sees it
                getattr(d, "rearm", lambda: None)()
            skills = self.skills = Skills(self.env, callback=compose(callback, *steps_cb))
            if prepare is not None and i > 1:
                # The preparation is not the pick: it has no planned path to watch. The monitor is made after it,
                # on the scene it leaves: a bowl in a drawer is seen only once the drawer is open again.
                out = prepare(skills)
                if not out.ok:
                    log.append(f"attempt {i}: preparation {out.skill} failed: {out.reason.value}")
                    last = f"preparation failed: {out.reason.value}"
                    continue
            mon = self.monitor(plan.object, noise=noise) if monitor else None
            if mon is not None:
                self.monitors.append(mon)
                skills.callback = compose(callback, *steps_cb, mon)
            result = self._pick(plan, c, skills, mon, arm, max_replans, log, i)
            steps += skills.steps
            if mon is not None:
                triggers += mon.triggers
                total_replans += result.replans
            # The pick's monitor watched the pick's path: later skills on self.skills run without it.
            skills.callback = callback
            if result.success:
                result.triggers, result.replans, result.steps = triggers, total_replans, steps
                result.kb_seconds = sum(m.kb_seconds for m in self.monitors)
                result.log = log
                return result
            last = result.reason
        return Execution(False, min(attempts, len(plan.ranked)), None, None, last, log=log, replans=total_replans,
                         triggers=triggers, kb_seconds=sum(m.kb_seconds for m in self.monitors), steps=steps)

    def _pick(self, plan: GraspPlan, c, skills, mon, arm, max_replans: int, log: list[str], attempt: int) -> Execution:
        """One attempt: pick with candidate `c`, replanning on the monitor's triggers."""
        from affordkb.kb.params import param
        from affordkb.sim import measure
        from affordkb.sim.gripper import force_limited_grip, set_grip_force
        from affordkb.sim.oracle import outside
        from affordkb.sim.skills import Outcome, Pose, Reason

        # The simulator's name of the object perceived as plan.object (sim.identity): the skills hand it only to the
        # judge's measurements (the slip in the hand, the pads' contacts); what the robot decides goes by its own.
        real = self.env.true_name(plan.object)
        with outside("the judge: the lift's height"):
            z0 = float(self.env.object_pose(real)[0][2])
        t0 = time.perf_counter()
        replans = 0
        # A force-limited grip: the position servo would squeeze a thin handle far less than a body.
        with force_limited_grip(self.env, param("grip_force")):
            while True:
                pose = Pose(c.pose[:3, 3].copy(), c.pose[:3, :3].copy())
                for a in arm:
                    pose = a.apply(pose)
                commanded = self.grip(plan.object, c) if self.grip is not None else param("grip_force")
                set_grip_force(self.env, commanded)
                if mon is not None:
                    mon.set_pick(c.pose, skills.p.pregrasp_standoff, skills.p.lift_height, c.width)
                # After a replan the arm is wherever the trigger left it: plan its configuration (IK) for the
                # new grasp rather than rotating there under OSC from a posture made for the old one.
                out = skills.pick(real, pose, plan_arm=True if replans else None)
                if out.reason is not Reason.ABORTED or mon is None or not mon.triggered:
                    break
                trig = mon.triggers[-1]
                log.append(f"attempt {attempt}: monitor trigger at step {trig.step} ({trig.skill}): {trig.reason}")
                if replans >= max_replans:
                    out = Outcome("pick", Reason.ABORTED, out.steps, {"failed": "replan limit"})
                    log.append(f"attempt {attempt}: replan limit ({max_replans}) reached")
                    break
                replans += 1
                held = skills.holds(real)
                new = self._replan(plan, skills, mon, held)
                if held:  # the grasp is made: only the lift is left, and replanning the grasp would undo it
                    top = float(c.pose[2, 3]) + skills.p.lift_height
                    out = skills.lift(real, max(0.0, top - float(skills.current_pose().pos[2])))
                    break
                if not new.ranked:
                    flagged = new.rejected.get("flagged", 0)
                    log.append(f"attempt {attempt}: replan {replans} found no acceptable grasp"
                               + (f" ({flagged} the monitor would stop again)" if flagged else ""))
                    return Execution(False, attempt, None, None, "no acceptable grasp after replan", replans=replans,
                                     planned_part=c.part)
                log.append(f"attempt {attempt}: replan {replans}: grasp {new.best.id} on the {new.best.part} "
                           f"(was {c.id} on the {c.part})")
                c = new.best
            held = skills.holds(real)
            with outside("the judge: lift, grip force"):
                lifted = (float(self.env.object_pose(real)[0][2]) - z0) * 100
                force = measure.grip_force(self.env, real).mean
        log.append(f"attempt {attempt}: grasp {c.id} on the {c.part}: {out.reason.value} "
                   f"({out.steps} control steps, {time.perf_counter() - t0:.1f} s), lifted {lifted:.1f} cm, "
                   f"grip {commanded:.1f} N")
        if out.ok and held:
            slip = out.detail.get("slip")
            with outside("the judge: the part touched"):
                part = touched_part(self.env, real) or c.part
            return Execution(True, attempt, c.id, part, "ok", slip and slip.max_mm, slip and slip.max_deg,
                             force, lifted, replans=replans, planned_part=c.part, commanded_force=commanded,
                             grasp_pose=c.pose.copy())
        return Execution(False, attempt, None, None, out.reason.value, replans=replans, planned_part=c.part)

    def _replan(self, plan: GraspPlan | _Held, skills, mon, held: bool) -> GraspPlan | None:
        """After a trigger: rise to the safe height (unmonitored), perceive again, plan again if not held."""
        from affordkb.perception.frame import FrameError

        self.retreat(skills, mon, held)
        t = float(self.env.sim.data.time)
        try:
            self.perceive(target=None if held else plan.object, held=plan.object if held else None, time_s=t)
        except FrameError as e:  # the hand hides the object from the camera: plan on the graph there is
            logger.info("re-perception at t=%.2f s failed (%s); replanning on the last scene graph", t, e)
        mon.resync()
        if held:
            return None
        # The planner's collision check is not the monitor's test (eq. 2 from the re-perceived poses): a grasp
        # it finds clear, the flagged one included, can be one the monitor stops again at once. Ask the monitor.
        standoff, lift = skills.p.pregrasp_standoff, skills.p.lift_height
        new, _target, _checker = self.plan(plan.task, plan.object, plan.method,
                                           veto=lambda c: mon.would_flag(c.pose, standoff, lift, c.width))
        return new

    def retreat(self, skills, mon=None, held: bool = False):
        """Straight up until the grip site is `safe_height` above the table and `clearance_above` above every
        neighbour (at most `max_height` above the table; the monitor paused); from a side approach, back
        along the approach first."""
        from affordkb.sim.skills import OPEN

        mp = monitor_params()
        cur = skills.current_pose()
        # Above the table by safe_height, and above the tallest neighbour by its clearance (a wine bottle
        # stands higher than the safe height), within the arm's comfortable reach.
        top = mon.top() + mp.clearance_above if mon is not None else -np.inf
        z = max(float(cur.pos[2]), self.table_top + mp.safe_height,
                min(top, self.table_top + mp.max_height))
        if mon is not None:
            mon.enabled = False
        try:
            if not held:
                skills.grip = OPEN  # stopped mid-close: rise with the fingers open, not closing on what they meet
            if not held and skills.command.approach[2] > -mp.vertical_approach:
                # A side approach: back out along it first, so that rising does not drag the open hand
                # along the object's side.
                skills.retreat(skills.p.pregrasp_standoff)
            target = skills.command.shifted((0.0, 0.0, z - float(skills.command.pos[2])))
            if held:
                held_obj = self.env.true_name(mon.obj) if mon is not None else None  # for the judge's slip
                return skills.transport(target, held_obj, skill="retreat", speed=mp.retreat_speed)
            return skills.move_to(target, skill="retreat", speed=mp.retreat_speed, pos_tol=mp.retreat_pos_tolerance)
        finally:
            if mon is not None:
                mon.enabled = True
                mon.set_free()

    def carry(self, obj: str, action, monitor: bool = True, max_replans: int = 3, disturbances=(),
              allow=()):
        """Run `action(skills) -> Outcome` on the held object (after a successful execute) under the monitor.
        See :meth:`affordkb.pipeline.Pipeline.carry`."""
        from affordkb.execution.disturbances import split
        from affordkb.sim.skills import Outcome, Reason

        skills = self.skills
        if skills is None:
            raise RuntimeError("carry needs a held object: call execute first")
        # A push that fired during the pick stays fired: the carry continues the same Skills (and steps).
        steps_cb, noise, _arm = split(disturbances)
        mon = self.monitor(obj, noise=noise, allow=allow) if monitor else None
        if mon is not None:
            mon.set_free()
            self.monitors.append(mon)
        user = skills.callback
        skills.callback = compose(*steps_cb, mon)
        replans, steps0 = 0, skills.steps
        try:
            while True:
                out = action(skills)
                if out.reason is not Reason.ABORTED or mon is None or not mon.triggered or replans >= max_replans:
                    break
                if not skills.holds(self.env.true_name(obj)):
                    break  # let go already: there is nothing left to carry
                replans += 1
                self._replan(_Held(obj), skills, mon, held=True)
        finally:
            skills.callback = user
        triggers = mon.triggers if mon is not None else []
        return Outcome(out.skill, out.reason, skills.steps - steps0,
                       {**out.detail, "replans": replans, "triggers": triggers})


@dataclass
class _Held:
    """What _replan needs of a plan when only the held object matters."""

    object: str


def touched_part(env, obj: str) -> str | None:
    """The part of `obj` the finger pads touch: the one both pads touch, else the one with most pad contacts."""
    from affordkb.sim import measure

    left, right = measure.pad_geoms(env)
    model = env.objects[obj]
    best, best_n = None, 0
    for part in model.model.parts:
        ids = np.array([env.sim.model.geom_name2id(g) for g in model.part_geoms(part.name)], dtype=int)
        if len(ids) == 0:
            continue
        n = int(measure.in_contact(env, left, ids)) + int(measure.in_contact(env, right, ids))
        if n > best_n:
            best, best_n = part.name, n
    return best
