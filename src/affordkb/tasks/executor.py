"""One trial of a suite task: build its scene, open what must be open, then for each object the goal
moves: perceive, plan a grasp (the method's criteria), pick it, carry it to where the goal puts it.

What a trial measures goes into one flat dict (a JSON line of the run): see :func:`run_trial`.
"""

from __future__ import annotations

import time
import traceback
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from affordkb.sim.oracle import outside
from affordkb.tasks.methods import METHODS, Method
from affordkb.tasks.params import trial_params
from affordkb.tasks.runner import Trial, contact_settings, provenance


class WorkerContext:
    """What a worker keeps across trials (one per process): the Prolog engine, the store, and the scene-graph
    builder with its language model, which takes seconds to load."""

    def __init__(self) -> None:
        from affordkb.kb.engine import shared_engine
        from affordkb.kb.store import Store, knowledge_graph
        from affordkb.perception.scene_graph import SceneGraphBuilder
        from affordkb.sim.params import ROBOT_BASE

        self.engine = shared_engine()
        self.store = Store(engine=self.engine)
        self.kb = knowledge_graph()
        self.builder = SceneGraphBuilder(self.kb, robot_base=ROBOT_BASE)


@dataclass
class Placement:
    """Where the goal puts one object: on a support or in a host's region (BDDL names resolved to sim)."""

    obj: str            # sim name
    relation: str       # "on" or "in"
    host: str           # sim name of the support or host ("table" for a table region)
    region: str | None  # the host's region, if the atom names one
    xy: tuple[float, float] | None  # a table region's centre
    atom: object        # the goal atom (tasks.bddl.Atom)
    spec: object
    names: dict

    def holds(self, env) -> bool:
        """The goal atom holds now (LIBERO's definition, tasks.goals)."""
        from affordkb.tasks.goals import atom_holds

        return atom_holds(env, self.spec, self.atom, self.names)


@dataclass
class TrialLog:
    """Accumulates one trial's measurements."""

    picks: list[bool] = field(default_factory=list)
    places: list[bool] = field(default_factory=list)
    stable: list[bool] = field(default_factory=list)
    forces: list[float] = field(default_factory=list)
    commanded: list[float] = field(default_factory=list)  # the grip force each pick commanded (grasp.force)
    holding: list[dict] = field(default_factory=list)  # each pick's least holding force (sim.holding), when measured
    parts: list[str | None] = field(default_factory=list)
    part_ok: list[bool] = field(default_factory=list)
    slip_mm: list[float] = field(default_factory=list)
    slip_deg: list[float] = field(default_factory=list)
    replans: int = 0
    triggers: list[str] = field(default_factory=list)
    reasons: list[str] = field(default_factory=list)
    lines: list[str] = field(default_factory=list)  # what happened, in order: for a user reading one trial
    watch: object = None  # the trial's sim.measure.DisplacementMonitor
    kb_seconds: float = 0.0
    steps: int = 0
    phase: dict[str, float] = field(default_factory=lambda: {"perceive": 0.0, "plan": 0.0, "execute": 0.0})

    def fail(self, why: str) -> None:
        self.reasons.append(why)
        self.lines.append(why)


def error_row(trial: Trial, e: BaseException) -> dict:
    """The row of a trial that raised: a failure that says what broke."""
    tb = traceback.format_exception_only(type(e), e)[-1].strip()
    return {"task": trial.task, "method": trial.method, "trial": trial.trial, "seed": trial.seed,
            "disturb": list(trial.disturb), "perception": trial.perception, "measure_holding": trial.measure_holding,
            "contact": contact_settings(), **provenance(), "success": False, "pick": False, "place": False,
            "collision": False, "stable": False, "grip_force": None, "replans": 0, "reason": f"error: {tb}",
            "error": tb, "seconds": 0.0}


def run_trial(trial: Trial, ctx: WorkerContext, video: str | Path | None = None) -> dict:
    """Runs one trial and returns its row (every field is a plain JSON value); `video`: an MP4 file to record
    the trial's control steps into (None: nothing rendered for it)."""
    from affordkb.demo import recording
    from affordkb.pipeline import Pipeline
    from affordkb.sim import measure
    from affordkb.tasks.goals import goal_atoms_status, goal_progress, goal_success
    from affordkb.tasks.libero import is_libero_name, run_libero_trial
    from affordkb.tasks.scenes import layout_from_spec
    from affordkb.tasks.suite import SUITE, load_task

    if is_libero_name(trial.task):
        return run_libero_trial(trial, ctx)
    t0 = time.perf_counter()
    method = METHODS[trial.method]
    task = SUITE[trial.task]
    spec = load_task(trial.task)
    ts = layout_from_spec(spec, trial.seed)
    scene = f"run-{trial.task}-{trial.trial}"
    pipe = Pipeline(scene, seed=trial.seed, engine=ctx.engine, store=ctx.store, layout=ts.layout, target=ts.target,
                    builder=ctx.builder, perception=trial.perception)
    log = TrialLog()
    try:
        pipe.reset()
        # robosuite's reward and _check_success answer the goal (the judge's, never read by the robot's decisions).
        pipe.env.set_success(goal_success(spec, ts.names), goal_progress(spec, ts.names))
        watch = log.watch = measure.DisplacementMonitor(pipe.env, exclude=tuple(_moved_objects(spec, ts)))
        with recording(pipe, video, caption=lambda: "; ".join(log.reasons) or "episode over"):
            _episode(pipe, spec, ts, method, trial, log)
        with outside("the judge: the goal"):
            status = goal_atoms_status(pipe.env, spec, ts.names)
        displaced = watch.displaced()
        warnings = pipe.env.warnings()
    finally:
        if pipe.env is not None:
            pipe.env.close()
        if ctx.store.has_scene(scene):
            ctx.store.drop(scene)
    goal_ok = all(status.values())
    parts_ok = all(log.part_ok) if log.part_ok else True
    success = goal_ok and parts_ok and len(log.picks) > 0 and all(log.picks)
    reason = "ok" if success else ("; ".join(log.reasons) or
                                   ("goal not met: " + ", ".join(k for k, v in status.items() if not v)
                                    if not goal_ok else "grasped the wrong part"))
    return {
        "task": trial.task, "method": trial.method, "trial": trial.trial, "seed": trial.seed,
        "disturb": list(trial.disturb), "perception": trial.perception, "measure_holding": trial.measure_holding,
        "contact": contact_settings(), **provenance(),
        "reasoning": task.reasoning,
        "success": success, "pick": bool(log.picks) and all(log.picks),
        "place": bool(log.places) and all(log.places) and goal_ok,
        "goal": status, "collision": bool(displaced),
        "displaced": {k: round(v, 4) for k, v in displaced.items()},
        "stable": bool(log.stable) and all(log.stable),
        "slip_mm": max(log.slip_mm, default=None), "slip_deg": max(log.slip_deg, default=None),
        "grip_force": sum(log.forces) / len(log.forces) if log.forces else None,
        "commanded_force": [round(f, 2) for f in log.commanded],
        "holding_force": log.holding if trial.measure_holding else None,
        "parts": log.parts, "part_ok": parts_ok,
        "replans": log.replans, "triggers": log.triggers, "reason": reason, "log": log.lines,
        "mujoco_warnings": {k: v for k, v in warnings.items() if v},
        "steps": log.steps, "kb_seconds": round(log.kb_seconds, 4),
        "phase_seconds": {k: round(v, 3) for k, v in log.phase.items()},
        "seconds": round(time.perf_counter() - t0, 3),
    }


def _episode(pipe, spec, ts, method: Method, trial: Trial, log: TrialLog) -> None:
    """Open the fixtures the task goes into, move each goal object, then set the fixtures' goal states."""
    placements = goal_placements(spec, ts)
    fixtures = _fixtures_to_open(spec, ts)
    prepare = _opener(fixtures) if fixtures else None
    task_name = spec.task
    for i, p in enumerate(placements):
        if not _move(pipe, p, task_name, method, log, prepare if i == 0 else None, first=i == 0,
                     disturb=(trial.disturb, trial.seed + i), constraint=_part_constraint(spec, ts, p.obj),
                     holding=trial.measure_holding):
            return
    for atom in _fixture_atoms(spec):
        _set_fixture(pipe, atom, ts, log)


def _move(pipe, p: Placement, task_name: str, method: Method, log: TrialLog, prepare, first: bool,
          disturb: tuple, constraint: str | None, holding: bool = False) -> bool:
    """Perceive, plan, pick and carry one object to its goal place; False when the trial cannot go on.
    `disturb` is (disturbance names, seed): the disturbances are made once the plan is known; `holding`: measure
    the pick's least holding force before carrying on (the judge's, from the state the pick left)."""
    from affordkb.execution.disturbances import Push
    from affordkb.kb.params import param
    from affordkb.sim.gripper import force_limited_grip, set_grip_force
    from affordkb.sim.skills import Reason, Skills

    if prepare is not None:
        # Open what the object goes into before looking, so perception and planning see the scene as it is.
        out = prepare(Skills(pipe.env))
        if not out.ok:
            log.fail(f"could not open the fixture: {out.reason.value}")
            return False
    t = time.perf_counter()
    _perceive(pipe, p.obj, log)
    log.phase["perceive"] += time.perf_counter() - t
    t = time.perf_counter()
    plan, _, _ = pipe.plan(task_name, p.obj, method.planner)
    log.phase["plan"] += time.perf_counter() - t
    why = Counter(r for r in plan.reasons.values() if r != "unchecked").most_common(3)
    log.lines.append(f"{p.obj}: {method.planner} plan for {task_name}: {len(plan.ranked)} acceptable grasps"
                     + (f", best on the {plan.ranked[0].part}" if plan.ranked else "")
                     + (" (rejected: " + ", ".join(f"{n} {w}" for w, n in why) + ")" if why else ""))
    names, seed = disturb
    disturbances = make_disturbances(names, pipe.env, p.obj, seed, plan.ranked[0].pose if plan.ranked else None)
    disturbances = [_Rebased(d, log.watch) if isinstance(d, Push) else d for d in disturbances]
    # One force-limited grip from the close to the release: the position servo squeezes a thin wall or
    # handle far less than a body, and switching servos while holding lets the object slip. The carry squeezes
    # with the force the pick chose for its grasp (grasp.force).
    with force_limited_grip(pipe.env, param("grip_force")):
        ex = _pick(pipe, p, plan, method, log, first, prepare, disturbances, constraint)
        if ex is None:
            return False
        set_grip_force(pipe.env, ex.commanded_force)
        if holding:
            _measure_holding(pipe, p.obj, ex, log)
        t = time.perf_counter()
        out = pipe.carry(p.obj, _placer(p), monitor=method.monitor, disturbances=disturbances,
                         allow=(p.host,) if p.host != "table" else ())
        log.phase["execute"] += time.perf_counter() - t
    log.replans += out.detail.get("replans", 0)
    log.triggers += [str(x) for x in out.detail.get("triggers", [])]
    log.steps += out.steps
    slip = out.detail.get("slip")
    mm = max(ex.slip_mm or 0.0, slip.max_mm if slip else 0.0)
    deg = max(ex.slip_deg or 0.0, slip.max_deg if slip else 0.0)
    log.slip_mm.append(mm)
    log.slip_deg.append(deg)
    held_through = out.reason is not Reason.LOST_GRASP
    params = trial_params()
    log.stable.append(held_through and mm <= params.stable_slip_mm and deg <= params.stable_slip_deg)
    # Let go and back off unwatched: the pick's monitor still sits on the skills, with the KB as it was then.
    pipe.skills.callback = None
    pipe.skills.retreat()
    with outside("the judge: the placement"):
        placed = p.holds(pipe.env)
    log.places.append(placed)
    if not out.ok:
        log.fail(f"placing {p.obj} failed: {out.reason.value}")
        return False
    if not placed:
        log.fail(f"{p.obj}: {p.atom} does not hold after release")
    return True


def _pick(pipe, p: Placement, plan, method: Method, log: TrialLog, first: bool, prepare, disturbances,
          constraint: str | None):
    """The monitored pick; the Execution when the object is held, else None (the failure logged)."""
    t = time.perf_counter()
    # Later objects must not reset the scene: what was placed before would be undone.
    ex = pipe.execute(plan, attempts=trial_params().attempts if first else 1, monitor=method.monitor, prepare=prepare,
                      disturbances=disturbances)
    log.phase["execute"] += time.perf_counter() - t
    log.kb_seconds += ex.kb_seconds
    log.steps += ex.steps
    log.replans += ex.replans
    log.lines += [f"{p.obj}: {line}" for line in ex.log]
    log.triggers += [str(x) for x in ex.triggers]
    log.picks.append(ex.success)
    log.parts.append(ex.part)
    if constraint is not None:
        log.part_ok.append(ex.part == constraint)
    if not ex.success:
        log.fail(f"pick of {p.obj} failed: {ex.reason}")
        log.stable.append(False)
        return None
    if ex.grip_force is not None:
        log.forces.append(ex.grip_force)
    log.commanded.append(ex.commanded_force)
    return ex


def _measure_holding(pipe, obj: str, ex, log: TrialLog) -> None:
    """The least force that holds the grasp just made, from the state the pick left (restored after)."""
    from affordkb.sim.holding import least_holding_force

    params = trial_params()
    h = least_holding_force(pipe.env, pipe.env.true_name(obj), ex.commanded_force, max_slip_mm=params.stable_slip_mm,
                            max_slip_deg=params.stable_slip_deg)
    log.holding.append({"object": obj, "part": ex.part, **h.row()})
    held = (f"{h.least:.1f} N" if h.least is not None else f"not held at {h.reach:.0f} N, the most pressed") + (
        "" if h.held_at_commanded else f", not held at the commanded {h.commanded:.1f} N")
    log.lines.append(f"{obj}: least holding force {held} ({h.probes} probes, {h.seconds:.1f} s)")


def _perceive(pipe, obj: str, log: TrialLog) -> None:
    """Perceive from the first camera (params.json "cameras") that sees the object: one in a drawer or
    behind a door is hidden from the front."""
    from affordkb.perception.frame import NotPerceived

    cameras = trial_params().cameras
    for i, cam in enumerate(cameras):
        pipe.camera = cam
        try:
            pipe.perceive(target=obj)
            return
        except NotPerceived:
            if i == len(cameras) - 1:
                raise
            log.lines.append(f"{obj}: not seen from {cam}, looking from {cameras[i + 1]}")


# -- disturbances ------------------------------------------------------------------------------------------------
class _Rebased:
    """A push whose own shove is not counted as a collision: the pushed object's displacement is measured
    from where the push left it."""

    def __init__(self, push, watch) -> None:
        self.push, self.watch = push, watch

    def __call__(self, skills, skill: str) -> bool:
        before = self.push.fired_at
        stop = self.push(skills, skill)
        n = self.push.neighbour
        if before is None and self.push.fired_at is not None and self.watch is not None and n in self.watch.start:
            with outside("the judge: where the push left its object"):
                self.watch.start[n] = skills.env.object_pose(n)[0].copy()
        return stop

    def rearm(self) -> None:
        self.push.rearm()


def make_disturbances(names, env, obj: str, seed: int, grasp=None) -> list:
    """The disturbances a trial asked for (registered names, execution.disturbances), in the order named, with
    the settings of params.json "disturb", drawn from the trial's seed: every method gets the same noise, arm
    error and push time. The push goes into the path to the method's own planned grasp (Push.for_trial). A
    disturbance the scene has nothing for (a push with no neighbour) is left out."""
    import numpy as np

    from affordkb.execution.disturbances import Situation, disturbance

    at = Situation(env, obj, seed, np.random.default_rng(seed), grasp)
    settings = trial_params().disturb
    made = [disturbance(name).for_trial(settings[name], at) for name in names]
    return [d for d in made if d is not None]


# -- what the goal asks for ------------------------------------------------------------------------------------
def goal_placements(spec, ts) -> list[Placement]:
    """The On/In atoms of the goal that move an object, in obj_of_interest order (then the file's order)."""
    atoms = [a for a in _positive_atoms(spec.goal) if a.predicate in ("on", "in") and a.args[0] in spec.objects]
    order = {n: i for i, n in enumerate(spec.obj_of_interest)}
    atoms.sort(key=lambda a: order.get(a.args[0], len(order)))
    return [_placement(spec, ts, a) for a in atoms]


def _positive_atoms(goal) -> list:
    """Atoms the goal asks to make true: those under And only (not under Or or Not)."""
    from affordkb.tasks.bddl import And, Atom

    if isinstance(goal, Atom):
        return [goal]
    if isinstance(goal, And):
        return [a for c in goal.children for a in _positive_atoms(c)]
    return []


def _placement(spec, ts, atom) -> Placement:
    obj, where = atom.args
    host, region, xy = ts.resolve(where)
    return Placement(ts.names[obj], atom.predicate, host, region, xy, atom, spec, ts.names)


def _fixture_atoms(spec) -> list:
    return [a for a in _positive_atoms(spec.goal) if a.predicate in ("open", "close")]


def _moved_objects(spec, ts) -> list[str]:
    """Sim names of the objects the task moves: their displacement is the task, not a collision."""
    return [p.obj for p in goal_placements(spec, ts)]


def _part_constraint(spec, ts, obj: str) -> str | None:
    inverse = {v: k for k, v in ts.names.items() if isinstance(v, str)}
    part = spec.grasp_parts.get(inverse.get(obj, obj))
    return part.lower() if part else None


def _fixtures_to_open(spec, ts) -> list[str]:
    """Fixtures with a door or drawer that a goal object goes into or comes out of: opened first."""
    hosts = []
    for a in [*spec.init, *_positive_atoms(spec.goal)]:
        if a.predicate != "in" or a.args[0] not in spec.objects:
            continue
        host = ts.resolve(a.args[1])[0]
        if host != "table" and host not in hosts and _joint_kind(ts, host) is not None:
            hosts.append(host)
    return hosts


def _joint(model):
    """The joint of a fixture's moving body (door hinge, drawer slide), or None."""
    return next((b.joint for b in model.bodies if b.joint is not None), None)


def _joint_kind(ts, host: str) -> str | None:
    joint = _joint(ts.layout.model(host))
    return joint.kind if joint is not None else None


def _opener(fixtures: list[str]):
    """A prepare step that opens each fixture's door or drawer, then moves the hand clear (scripted on the
    simulator's state, in a perceived run too: the suite's fixture handling is not perceived)."""
    @outside("scripted: opening a fixture")
    def prepare(skills):
        from affordkb.sim import measure
        from affordkb.sim.skills import Outcome, Reason

        out = Outcome("prepare", Reason.OK, 0)
        for f in fixtures:
            if measure.is_open(skills.env, f):
                continue  # opened before the first attempt (and the scene has not been reset since)
            joint = _joint(skills.env.objects[f].model)
            if joint.kind == "hinge":
                # Wide: a door opened less stands across the space in front of the opening.
                out = skills.open_door(f, trial_params().door_open_angle)
            else:
                # All the way (the joint's range, less a margin): what lies at the back of the drawer must come
                # out from under the cabinet's top to be seen and grasped from above.
                out = skills.open_drawer(f, trial_params().drawer_open_fraction * max(abs(r) for r in joint.range))
            if not out.ok:
                return out
            skills.retreat()
        return out
    return prepare


@outside("scripted: setting a fixture's goal state")
def _set_fixture(pipe, atom, ts, log: TrialLog) -> None:
    from affordkb.sim import measure
    from affordkb.sim.skills import Skills

    fixture = ts.resolve(atom.args[0])[0]  # LIBERO also writes (Open <fixture>_<region>)
    kind = _joint_kind(ts, fixture)
    want_open = atom.predicate == "open"
    if (measure.is_open if want_open else measure.is_closed)(pipe.env, fixture):
        return
    sk = Skills(pipe.env)
    if kind == "hinge":
        out = sk.open_door(fixture) if want_open else sk.close_door(fixture)
    else:
        out = sk.open_drawer(fixture) if want_open else sk.close_drawer(fixture)
    if not out.ok:
        log.fail(f"could not {atom.predicate} {fixture}: {out.reason.value}")


def _placer(p: Placement):
    """The carry action that puts the held object where the goal wants it: its target is scripted on the simulator's
    poses of the host and of the object in the hand, in a perceived run too (the same for every method; see the
    README); the carry there runs under the guard, its monitor on the tracker's poses."""
    def action(skills):
        env = skills.env
        if p.host == "table":
            return skills.place_object(p.obj, (*p.xy, env.layout.table_top))
        if p.relation == "in":
            model = env.objects[p.host].model
            reg = model.region(p.region) if p.region else model.regions[0]
            # Under a shell (a microwave) the object goes in through the front, not from above.
            if reg.closed:
                return skills.insert(p.obj, p.host, p.region)
            return skills.put_in(p.obj, p.host, p.region)
        return skills.place_object(p.obj, _top_centre(env, p.host))
    return action


@outside("scripted placement: the top of the host")
def _top_centre(env, host: str):
    """The point on top of a support where a placed object's bottom centre goes."""
    import numpy as np

    from affordkb.objects.facts import object_facts

    facts = object_facts(env.objects[host].model)
    t = env.object_pose_matrix(host)
    top = np.array([(facts.bbox_lo[0] + facts.bbox_hi[0]) / 2, (facts.bbox_lo[1] + facts.bbox_hi[1]) / 2,
                    facts.bbox_hi[2]])
    return t[:3, :3] @ top + t[:3, 3]
