"""One scene end to end: simulate, perceive, write the scene graph, plan a grasp, execute it.

The demo, `affordkb plan` and the task runs share this; each step is a method so that a caller can stop
after any of them (plan without executing, perceive without planning).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from affordkb.grasp.collision import CollisionChecker
from affordkb.grasp.geometry import ObjectGeometry
from affordkb.grasp.plan import GraspPlan
from affordkb.grasp.planner import GraspPlanner, Veto
from affordkb.kb.engine import PrologEngine, shared_engine
from affordkb.kb.namespace import AKB
from affordkb.kb.store import Store, knowledge_graph
from affordkb.perception.scene_graph import SceneGraph, SceneGraphBuilder, SceneWriter
from affordkb.perception.sources import frame_from_sim

logger = logging.getLogger(__name__)
ROBOT_BASE = np.array([-0.56, 0.0, 0.912])  # robosuite's Panda base in the table arena


@dataclass
class Execution:
    """What happened when the Panda executed a plan.

    ``part`` is the part the finger pads touch in the simulation when the grasp holds (the plan's label
    when no pad touches a part geom); ``planned_part`` is the plan's label. ``replans`` counts the
    monitor's triggers that led to a new plan; ``triggers`` holds them all (sim.monitor.Trigger).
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


class Pipeline:
    """A built-in scene with its knowledge base, perception and planner."""

    def __init__(self, scene: str, seed: int = 0, engine: PrologEngine | None = None, store: Store | None = None,
                 encoder: str = "auto", camera: str = "agentview", size: int = 256, layout=None,
                 target: str | None = None, builder: SceneGraphBuilder | None = None) -> None:
        """`scene` names a built-in scene, or, with `layout` given, only the scene's graph in the store.
        `builder` shares a scene-graph builder (its language model takes seconds to load) across pipelines."""
        from affordkb.sim.builtin import builtin_scene

        self.scene, self.seed, self.camera, self.size = scene, seed, camera, size
        if layout is None:
            self.layout, self.target = builtin_scene(scene, seed)
        else:
            self.layout, self.target = layout, target
        self.engine = engine or shared_engine()
        if store is None:
            store = Store(engine=self.engine)
            # The engine outlives pipelines: a scene of this name left in Prolog by an earlier pipeline
            # would mix its triples with ours (two risk scores on one edge).
            store.drop(scene)
        self.store = store
        self.kb = builder.kb if builder is not None else knowledge_graph()
        self.builder = builder or SceneGraphBuilder(self.kb, encoder=encoder, robot_base=ROBOT_BASE)
        self.writer = SceneWriter(self.store, scene)
        self.planner = GraspPlanner(self.engine)
        self.env = None
        self.cameras = None  # one offscreen renderer per environment, made on the first render
        self.frame = None
        self.graph: SceneGraph | None = None
        self.skills = None  # the live Skills after execute (the object held), for carry and the caller
        self.monitors: list = []  # the execution monitors of the last execute and carries since

    def reset(self) -> None:
        """Build (or reset) the simulated scene to its fixed initial state and let it settle."""
        from affordkb.sim.env import make_env

        if self.env is None:
            self.env = make_env(self.layout)
        else:
            self.env.reset()
        self.env.settle()

    def perceive(self, target: str | None = None, time_s: float = 0.0, held: str | None = None) -> SceneGraph:
        """Render the camera, build the scene graph and write it (as a diff) into the scene's graph.

        `target` is the object about to be grasped and `held` the one in the hand (risk edges go from it,
        and it is written as held: akb:holds).
        """
        from affordkb.sim.camera import Cameras

        if self.env is None:
            self.reset()
        if self.cameras is None:
            self.cameras = Cameras(self.env, width=self.size, height=self.size)
        self.frame = frame_from_sim(self.cameras.render(self.camera), time=time_s)
        self.graph = self.builder.build(self.frame, target=target, held=held)
        self.writer.write(self.graph)
        return self.graph

    def find(self, category) -> str:
        """The perceived object of a category (IRI or local name), asked of the knowledge base."""
        cls = category if str(category).startswith("http") else str(AKB[str(category)])
        rows = self.engine.query(f"instance_of(O, '{cls}'), object(O)", scene=self.scene, limit=10).rows
        if not rows:
            raise LookupError(f"no perceived object of category {cls.split('#')[-1]} in scene {self.scene}")
        return str(rows[0]["O"]).split("#")[-1]

    def plan(self, task: str, obj: str, method: str = "full", veto: Veto | None = None
             ) -> tuple[GraspPlan, ObjectGeometry, CollisionChecker]:
        """Plan a grasp. Geometry comes from the simulator's models at their true poses (pose estimation is a
        later stage); the object's category, parts and the knowledge come from the scene graph. `veto` rules
        candidates out beyond the planner's checks (see GraspPlanner.plan; a replan passes the monitor's)."""
        target = ObjectGeometry.from_sim(self.env, obj)
        # The hand opens fully before it closes on the object (as Skills.pick does): check that motion.
        checker = CollisionChecker.from_env(self.env, preshape=False)
        return self.planner.plan(self.scene, task, target, checker, method, veto=veto), target, checker

    def execute(self, plan: GraspPlan, attempts: int = 5, callback=None, monitor: bool = True, prepare=None,
                max_replans: int = 3, disturbances=()) -> Execution:
        """Pick with the ranked grasps in turn: an unreachable or failed grasp resets the scene and tries the
        next one (at most `attempts`).

        Args:
            callback: A Skills step callback of the caller's, called every control step before the monitor.
            monitor: Run the execution monitor (sim.monitor): a trigger stops the skill, the hand rises to
                the safe height, the scene is perceived again and planned again (GraspPlanner, same task and
                method) from where things are now, and the pick continues with the new plan's best grasp
                (at most `max_replans` times per attempt; one more trigger fails the attempt).
            prepare: `prepare(skills) -> Outcome`, run after each reset, before that attempt's pick (not
                before the first attempt: the caller has prepared the scene it planned in), e.g. opening
                a door; a failed prepare fails the attempt.
            disturbances: sim.disturb objects: step callbacks (Push, re-armed at each attempt; its step
                counts from the attempt's start), PoseNoise (on the monitor's poses), ArmError (on the
                commanded grasp).

        After a successful execute the object is held and lifted and `self.skills` is the live Skills, its
        callback `callback` again (the pick's monitor and disturbances are off it).
        """
        from affordkb.sim.disturb import split
        from affordkb.sim.monitor import ExecutionMonitor, compose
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
            mon = ExecutionMonitor(self, plan.object, noise=noise) if monitor else None
            if mon is not None:
                self.monitors.append(mon)
            skills = self.skills = Skills(self.env, callback=compose(callback, *steps_cb, mon))
            if prepare is not None and i > 1:
                if mon is not None:
                    mon.enabled = False  # the preparation is not the pick: it has no planned path to watch
                out = prepare(skills)
                if mon is not None:
                    mon.enabled = True
                    mon.resync()
                if not out.ok:
                    log.append(f"attempt {i}: preparation {out.skill} failed: {out.reason.value}")
                    last = f"preparation failed: {out.reason.value}"
                    continue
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
        from affordkb.sim.gripper import force_limited_grip
        from affordkb.sim.skills import Outcome, Pose, Reason

        z0 = float(self.env.object_pose(plan.object)[0][2])
        t0 = time.perf_counter()
        replans = 0
        # A force-limited grip: the position servo would squeeze a thin handle far less than a body.
        with force_limited_grip(self.env, param("grip_force")):
            while True:
                pose = Pose(c.pose[:3, 3].copy(), c.pose[:3, :3].copy())
                for a in arm:
                    pose = a.apply(pose)
                if mon is not None:
                    mon.set_pick(c.pose, skills.p.pregrasp_standoff, skills.p.lift_height, c.width)
                # After a replan the arm is wherever the trigger left it: plan its configuration (IK) for the
                # new grasp rather than rotating there under OSC from a posture made for the old one.
                out = skills.pick(plan.object, pose, plan_arm=True if replans else None)
                if out.reason is not Reason.ABORTED or mon is None or not mon.triggered:
                    break
                trig = mon.triggers[-1]
                log.append(f"attempt {attempt}: monitor trigger at step {trig.step} ({trig.skill}): {trig.reason}")
                if replans >= max_replans:
                    out = Outcome("pick", Reason.ABORTED, out.steps, {"failed": "replan limit"})
                    log.append(f"attempt {attempt}: replan limit ({max_replans}) reached")
                    break
                replans += 1
                held = measure.grasp_held(self.env, plan.object)
                new = self._replan(plan, skills, mon, held)
                if held:  # the grasp is made: only the lift is left, and replanning the grasp would undo it
                    top = float(c.pose[2, 3]) + skills.p.lift_height
                    out = skills.lift(plan.object, max(0.0, top - float(skills.current_pose().pos[2])))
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
            held = measure.grasp_held(self.env, plan.object)
            lifted = (float(self.env.object_pose(plan.object)[0][2]) - z0) * 100
            force = measure.grip_force(self.env, plan.object).mean
        log.append(f"attempt {attempt}: grasp {c.id} on the {c.part}: {out.reason.value} "
                   f"({out.steps} control steps, {time.perf_counter() - t0:.1f} s), lifted {lifted:.1f} cm")
        if out.ok and held:
            slip = out.detail.get("slip")
            part = touched_part(self.env, plan.object) or c.part
            return Execution(True, attempt, c.id, part, "ok", slip and slip.max_mm, slip and slip.max_deg,
                             force, lifted, replans=replans, planned_part=c.part)
        return Execution(False, attempt, None, None, out.reason.value, replans=replans, planned_part=c.part)

    def _replan(self, plan: GraspPlan, skills, mon, held: bool) -> GraspPlan | None:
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
        from affordkb.sim.monitor import monitor_params
        from affordkb.sim.skills import OPEN

        mp = monitor_params()
        cur = skills.current_pose()
        # Above the table by safe_height, and above the tallest neighbour by its clearance (a wine bottle
        # stands higher than the safe height), within the arm's comfortable reach.
        top = mon.top() + mp["clearance_above"] if mon is not None else -np.inf
        z = max(float(cur.pos[2]), self.layout.table_top + mp["safe_height"],
                min(top, self.layout.table_top + mp["max_height"]))
        if mon is not None:
            mon.enabled = False
        try:
            if not held:
                skills.grip = OPEN  # stopped mid-close: rise with the fingers open, not closing on what they meet
            if not held and skills._cmd.approach[2] > -mp["vertical_approach"]:
                # A side approach: back out along it first, so that rising does not drag the open hand
                # along the object's side.
                skills.retreat(skills.p.pregrasp_standoff)
            target = skills._cmd.shifted((0.0, 0.0, z - float(skills._cmd.pos[2])))
            if held:
                return skills._carry(target, mon.obj if mon is not None else None, "retreat", speed=mp["retreat_speed"])
            return skills.move_to(target, skill="retreat", speed=mp["retreat_speed"], pos_tol=0.02)
        finally:
            if mon is not None:
                mon.enabled = True
                mon.set_free()

    def carry(self, obj: str, action, monitor: bool = True, max_replans: int = 3, disturbances=(),
              allow=()):
        """Run `action(skills) -> Outcome` on the held object (after a successful execute) under the monitor.

        `action` is e.g. ``lambda sk: sk.put_in(obj, host)`` or ``lambda sk: sk.place_object(obj, pos)``;
        `allow` names what the object may come near by design (the host it goes into or onto), else the
        monitor would stop every placement as it arrives.

        What "replan" means for a carry: on a trigger the action stops, the hand rises straight up to the
        safe height (sim/params.json monitor.safe_height above the table), the scene is perceived again
        (with the object held) and the action runs again from there, so its straight path now starts
        above what was in the way. At most `max_replans` times; one more trigger fails with ABORTED.
        The outcome's detail holds "replans" and "triggers". Of `disturbances`, pushes and pose noise
        apply (a push that already fired in the pick does not fire again); an ArmError acts on grasps only.
        """
        from affordkb.sim import measure
        from affordkb.sim.disturb import split
        from affordkb.sim.monitor import ExecutionMonitor, compose
        from affordkb.sim.skills import Outcome, Reason

        skills = self.skills
        if skills is None:
            raise RuntimeError("carry needs a held object: call execute first")
        # A push that fired during the pick stays fired: the carry continues the same Skills (and steps).
        steps_cb, noise, _arm = split(disturbances)
        mon = ExecutionMonitor(self, obj, noise=noise, allow=allow) if monitor else None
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
                if not measure.grasp_held(self.env, obj):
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
