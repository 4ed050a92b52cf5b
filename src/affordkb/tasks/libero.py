"""LIBERO's tasks by name (a suite, ``suite:index``, a task's name, or any BDDL file) and one trial of one.

A trial is LIBERO's: its environment for the task's BDDL file, one of its fixed initial states (trial ``i`` takes
init state ``i`` of the task's init file, as LIBERO's evaluations do), and its own success check
(``_check_success``) as the verdict, within the suite's step limit (``libero.json``). What acts is ours: the
robot perceives LIBERO's camera, writes the scene graph, asks the knowledge base and the planner for a grasp,
and our skills drive LIBERO's Panda.

What a trial does: in the order a person would take (a drawer opened before something goes in, closed after),
it opens, closes and turns LIBERO's fixtures (sim/libero/fixtures.py: scripted on LIBERO's joints and handles, as our
own suite's fixture handling is, not perceived), and picks each object the goal puts on or in something, perceived,
and sets it down there. Goals it cannot do yet (setting down on a region of the table, putting in through a
microwave's side, pushing) end the trial with a reason saying so.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from affordkb.params_file import read_json
from affordkb.sim.libero.env import SUPPORTS

SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10", "libero_90")
PARAMS_FILE = Path(__file__).with_name("libero.json")
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LiberoTask:
    """One LIBERO task: ``slug`` names it in runs (``libero_object:3``, or the BDDL file's path)."""

    slug: str
    name: str
    bddl: Path
    suite: str | None = None
    index: int | None = None

    @property
    def max_steps(self) -> int:
        p = params()
        return int(p["max_steps"].get(self.suite, p["default_max_steps"]))

    def init_states(self) -> np.ndarray | None:
        """LIBERO's fixed initial states of the task (rows of flattened simulator states); None for a BDDL file of
        no suite, whose objects LIBERO's placement samplers place."""
        if self.suite is None:
            return None
        return _suite(self.suite).get_task_init_states(self.index)


@lru_cache(maxsize=1)
def params() -> dict:
    return {k: v for k, v in read_json(PARAMS_FILE).items() if not k.startswith("_")}


def is_libero_name(name: str) -> bool:
    """Whether a task name on a command line is LIBERO's (a suite, ``suite:i``, a LIBERO task name or a .bddl)."""
    return name.startswith(SUITES) or name.endswith(".bddl") or name.upper().startswith(
        ("KITCHEN_", "LIVING_ROOM_", "STUDY_"))


@lru_cache(maxsize=8)
def _suite(name: str):
    from affordkb.sim.libero.install import activate

    activate()
    from libero.libero import benchmark

    return benchmark.get_benchmark_dict()[name]()


def suite_tasks(suite: str) -> list[LiberoTask]:
    """The tasks of one of LIBERO's suites, in LIBERO's order."""
    from affordkb.sim.libero.install import benchmark_root

    if suite not in SUITES:
        raise KeyError(f"no LIBERO suite {suite!r}; suites: {', '.join(SUITES)}")
    s, root = _suite(suite), benchmark_root() / "bddl_files"
    return [LiberoTask(f"{suite}:{i}", t.name, root / t.problem_folder / t.bddl_file, suite, i)
            for i, t in enumerate(s.tasks)]


def resolve(name: str) -> list[LiberoTask]:
    """The LIBERO tasks a name means: a suite (all its tasks), ``suite:index``, a task's name (found in the suites),
    or a path to a BDDL file, which is read first so that a malformed one fails with ``file:line`` and runs nothing.

    Raises:
        KeyError: An unknown suite, an index out of range or a task name no suite holds.
        affordkb.tasks.bddl.BDDLError: A malformed BDDL file (its message starts with ``file:line:``).
        affordkb.sim.libero.install.LiberoMissing: LIBERO is not installed (the message says how to).
    """
    if name.endswith(".bddl"):
        from affordkb.tasks.bddl import load_bddl

        path = Path(name).expanduser()
        if not path.is_file():
            raise KeyError(f"no BDDL file {name}")
        spec = load_bddl(path)
        known = {str(t.bddl.resolve()): t for s in SUITES for t in suite_tasks(s)}
        return [known.get(str(path.resolve()), LiberoTask(str(path), spec.problem, path))]
    suite, _, index = name.partition(":")
    if suite in SUITES:
        tasks = suite_tasks(suite)
        if not index:
            return tasks
        if not index.isdigit() or int(index) >= len(tasks):
            raise KeyError(f"{name}: {suite} has tasks 0 to {len(tasks) - 1}")
        return [tasks[int(index)]]
    for s in SUITES:
        for t in suite_tasks(s):
            if t.name == name:
                return [t]
    raise KeyError(f"no LIBERO task {name!r}: name a suite ({', '.join(SUITES)}), suite:index, a task of "
                   "`affordkb run --list`, or a .bddl file")


def task_by_slug(slug: str) -> LiberoTask:
    [task] = resolve(slug)
    return task


# -- one trial ------------------------------------------------------------------------------------------------
def run_libero_trial(trial, ctx) -> dict:
    """One trial of a LIBERO task (``trial.task`` a slug of :func:`resolve`); its row, LIBERO's verdict in
    ``success`` and ``check_ran``."""
    from affordkb.perceived_scene import PerceivedScene
    from affordkb.sim.libero.env import LiberoEnv
    from affordkb.tasks.bddl import load_bddl
    from affordkb.tasks.methods import METHODS
    from affordkb.tasks.runner import contact_settings, provenance

    if trial.perception != "perceived":
        raise ValueError("LIBERO trials run perceived only (the oracle ablation is not built for LIBERO's scenes)")
    t0 = time.perf_counter()
    task = task_by_slug(trial.task)
    spec = load_bddl(task.bddl)
    p = params()
    env = LiberoEnv(task.bddl, params=_sim_params(p))
    lines: list[str] = []
    scene = f"libero-{trial.trial}-{abs(hash(trial.task)) % 10**8}"
    try:
        env.reset(seed=trial.seed)
        states = task.init_states()
        if states is not None:
            env.set_init_state(states[trial.trial % len(states)])
            lines.append(f"init state {trial.trial % len(states)} of {len(states)} (LIBERO's init file)")
        env.settle(p["wait_steps"])
        env.perceived_run = True
        scene_kb = PerceivedScene(scene, engine=ctx.engine, store=ctx.store,
                                  builder=_rebased(ctx.builder, env.robot_base()))
        budget = Budget(env, task.max_steps)
        planner = METHODS[trial.method].planner  # the method's grasp choice; LIBERO trials run no monitor yet
        picked, placed, reason = _pick_and_place(env, scene_kb, spec, budget, planner, trial.seed, lines, p)
        env.perceived_run = False
        success = budget.succeeded_at is not None or env.check_success()
    finally:
        env.close()
        if ctx.store.has_scene(scene):
            ctx.store.drop(scene)
    return {
        "task": trial.task, "method": trial.method, "trial": trial.trial, "seed": trial.seed,
        "disturb": list(trial.disturb), "perception": trial.perception, "measure_holding": trial.measure_holding,
        "contact": contact_settings(), **provenance(), "libero": True, "suite": task.suite,
        "language": env.language, "check_ran": True, "success": success, "pick": picked, "place": placed,
        "collision": False, "stable": picked, "grip_force": None, "replans": 0,
        "reason": "ok" if success else (reason or "LIBERO's check: goal not met"),
        "steps": budget.used, "max_steps": task.max_steps, "succeeded_at": budget.succeeded_at, "log": lines,
        "seconds": round(time.perf_counter() - t0, 3),
    }


def _sim_params(p: dict):
    """Our simulation parameters with what LIBERO's trials change: a grasp's approach stops within
    approach_pos_tolerance_m of the planned pose (the perceived geometry is a few millimetres off, and the hand
    that touches the object first stops short of it), and a fixture's handle is dragged at the fixture's
    drag_speed."""
    import dataclasses

    from affordkb.sim.params import default_params

    sim = default_params()
    return dataclasses.replace(sim, skills=dataclasses.replace(
        sim.skills, approach_pos_tolerance=p["approach_pos_tolerance_m"], drag_speed=p["fixture"]["drag_speed"]))


class Budget:
    """Counts the control steps of a trial against the suite's limit and asks LIBERO's check after each, as LIBERO's
    evaluations do (an episode is won at the first step the goal holds); the skills' callback stops there."""

    def __init__(self, env, limit: int) -> None:
        self.env, self.limit, self.used = env, limit, 0
        self.succeeded_at: int | None = None

    def __call__(self, skills, skill: str) -> bool:
        self.used += 1
        if self.succeeded_at is None and self.env.check_success():
            self.succeeded_at = self.used
        return self.spent or self.succeeded_at is not None

    @property
    def spent(self) -> bool:
        return self.used >= self.limit


def _rebased(builder, robot_base):
    """The worker's scene-graph builder (its language model loaded once) for a robot standing at ``robot_base``:
    LIBERO's Panda stands elsewhere than ours, and the relations "in front of the robot" are measured from it."""
    import copy

    b = copy.copy(builder)
    b.robot_base = np.asarray(robot_base, dtype=float)
    return b


FIXTURE_VERBS = ("open", "close", "turnon", "turnoff")


@dataclass(frozen=True)
class Step:
    """One thing a trial does: put ``obj`` on or in ``host`` (``verb`` "on" or "in"; ``region`` the host's region
    when the host opens, a drawer's inside), or open, close or turn on or off the fixture state ``obj``."""

    verb: str
    obj: str
    host: str | None = None
    region: str | None = None


def _goals(spec) -> list[Step] | str:
    """The goal's atoms as steps in the order a person would take them: fixtures opened and turned first (and a
    fixture opened before something goes into it, though the goal does not say so), then the objects put on or in
    their targets in the goal's order, then fixtures closed (LIBERO's goals are conjunctions: "put the bowl in the
    drawer and close it" lists the close first). Or why the goal is not built yet."""
    from affordkb.kb.namespace import AKB

    atoms = spec.goal_atoms
    if not atoms:
        return "the goal names nothing to do"
    first: list[Step] = []
    puts: list[Step] = []
    last: list[Step] = []
    for atom in atoms:
        if atom.predicate in FIXTURE_VERBS and len(atom.args) == 1:
            step = Step(atom.predicate, atom.args[0])
            (last if atom.predicate == "close" else first).append(step)
            continue
        if atom.predicate not in ("on", "in") or len(atom.args) != 2:
            return f"goal {atom} is not built for LIBERO yet: only On, In, Open, Close, TurnOn and TurnOff"
        obj, where = atom.args
        host = spec.regions[where].target if where in spec.regions else where
        if spec.type_of(host) in SUPPORTS:
            return f"goal {atom}: setting down on a region of the {spec.type_of(host)} is not built for LIBERO yet"
        region = where if where != host else None
        if (atom.predicate == "in" and region is not None and _affords(spec.type_of(host), AKB.Openable)
                and Step("open", where) not in first):
            first.append(Step("open", where))
        puts.append(Step(atom.predicate, obj, host, region))
    return first + puts + last


def _affords(libero_category: str, affordance) -> bool:
    """Whether the knowledge base says objects of this LIBERO category afford ``affordance`` (AKB.Openable: a
    cabinet's drawers, a microwave; AKB.Turnable: a stove's knob)."""
    from affordkb.kb.knowledge import CategoryKnowledge
    from affordkb.kb.namespace import AKB
    from affordkb.kb.store import knowledge_graph
    from affordkb.sim.libero.categories import class_of

    return affordance in CategoryKnowledge(knowledge_graph()).object_affordances(AKB[class_of(libero_category)[0]])


def _perceived(graph, env, name: str, scene_kb=None, instruction: str = "", of: tuple[str, ...] = ()) -> str:
    """The perceived object that is the goal's ``name``, known by its category. Where several of it are seen: the one
    the instruction's words after its noun describe ("the bowl between the plate and the ramekin"), or, for the
    goal's target (``of``: the nouns of the object put there), the landmark the words after the object's noun name
    ("the white mug on the left plate"); rules/reference.pl's referent/3 decides over the scene graph. LookupError
    when none is seen, or the words do not tell which (the message says why)."""
    from affordkb.perception.reference import phrase_after, where
    from affordkb.sim.libero.categories import class_of

    cls, label = class_of(env.category_of(name))
    seen = [o.name for o in graph.objects if str(o.category).split("#")[-1] == cls]
    if len(seen) == 1:
        return seen[0]
    if not seen:
        raise LookupError(f"no perceived {label} for {name}")
    if scene_kb is None:
        raise LookupError(f"{len(seen)} perceived {label}s for {name}")
    nouns = of or (env.category_of(name).replace("_", " "), label)
    phrase = next((ph for ph in (phrase_after(instruction, n) for n in nouns) if ph), "")
    place = where(phrase)
    if of:
        if place is None or not place.landmarks:
            raise LookupError(f"{len(seen)} perceived {label}s, and the instruction says no one of them for {name} "
                              f"(after the {nouns[-1]}: {phrase!r})")
        return _landmark(graph, scene_kb, place.landmarks[-1])
    if place is None:
        raise LookupError(f"{len(seen)} perceived {label}s, and the instruction's words after the {label} "
                          f"({phrase!r}) say no place that tells which")
    return _referent(scene_kb, cls, label, place, [] if place.relation == "side" else
                     [_landmark(graph, scene_kb, w) for w in place.landmarks])


def _nouns(env, name: str) -> tuple[str, ...]:
    """The words an instruction may call an object by: its LIBERO category's, its class's label."""
    from affordkb.sim.libero.categories import class_of

    return env.category_of(name).replace("_", " "), class_of(env.category_of(name))[1]


def _landmark(graph, scene_kb, words: str) -> str:
    """The one perceived object a landmark's words name ("the ramekin", "the left plate")."""
    from affordkb.perception.reference import Where, side_of

    side, noun = side_of(words)
    match = scene_kb.builder.grounder.best(noun, "category")
    mine = [o.name for o in graph.objects if match is not None and o.category == match.term]
    if side is not None and len(mine) > 1:
        return _referent(scene_kb, match.term.split("#")[-1], noun, Where("side", (side,)), [])
    if len(mine) != 1:
        known = match.term.split("#")[-1] if match else "no category"
        raise LookupError(f"{len(mine)} perceived {noun} ({known}) for the landmark '{words}'")
    return mine[0]


def _referent(scene_kb, cls: str, label: str, place, landmarks: list[str]) -> str:
    """referent/3's answer for ``place`` (reference.Where) with its landmarks as perceived objects."""
    from affordkb.kb.goals import Term, Var, goal
    from affordkb.kb.namespace import AKB

    if place.relation == "side":
        # Sides as the words' speaker sees them: LIBERO's instructions speak as its camera sees the table (facing
        # the robot), the camera this scene was perceived from.
        viewer = scene_kb.frame.extrinsics[:2, 3]
        args = (place.landmarks[0], float(viewer[0]), float(viewer[1]))
    else:
        args = tuple(landmarks)
    where_term = Term(place.relation, args) if args else place.relation
    rows = scene_kb.engine.query(goal("referent", str(AKB[cls]), where_term, Var("O")), scene=scene_kb.scene,
                                 limit=1).rows
    if not rows:
        raise LookupError(f"no perceived {label} is {place.relation.replace('_', ' ')} "
                          f"{' and '.join(place.landmarks) or 'the table centre'}")
    return str(rows[0]["O"]).split("#")[-1]


def _pick_and_place(env, scene_kb, spec, budget, method: str, seed: int, lines: list[str], p: dict):
    """For each atom of the goal: perceive, plan and pick its object, set it down on or in its target. Then wait,
    asking LIBERO's check at each step, until the steps run out; (picked, placed, reason)."""
    from affordkb.perception.detectors.sim import SimDetector
    from affordkb.sim.camera import Cameras
    from affordkb.sim.skills import Skills, hold_action

    goals = _goals(spec)
    if isinstance(goals, str):
        return False, False, goals
    cams = Cameras(env, p["image_size"], p["image_size"])
    detector = SimDetector(anonymous=True, labels=env.labels(), seed=seed)
    skills = Skills(env, callback=budget, feel=True)
    picked = placed = True
    for step in goals:
        if budget.succeeded_at is not None:
            break
        if step.verb in FIXTURE_VERBS:
            reason = _articulate(env, skills, step, budget, lines, p["fixture"])
        else:
            picked_one, placed_one, reason = _one(env, scene_kb, spec, budget, method, cams, detector, skills,
                                                  step, goals, lines, p)
            picked, placed = picked and picked_one, placed and placed_one
        if reason is not None:
            return picked, placed, reason
    if budget.succeeded_at is None:
        # What was let go falls and settles; LIBERO's check is asked at each step until the steps run out.
        hold = hold_action(env)
        while not budget.spent and budget.succeeded_at is None:
            env.step(hold)
            budget(skills, "wait")
    return picked, placed, None


def _way_in(env, step: Step, cell: float):
    """For a put into a region covered from above (a microwave's inside), its open side (fixtures.Opening); None
    for any other put; a reason when the region has no way in."""
    from affordkb.sim.libero.fixtures import open_part_of_region, opening

    if step.verb != "in" or step.region is None:
        return None
    try:
        open_part_of_region(env, step.region, cell)
        return None
    except LookupError as covered:
        try:
            return opening(env, step.region)
        except LookupError as walled:
            return f"{covered}; and {walled}"


def _unreachable(env, skills, p: dict, way_in=None):
    """A planner veto (grasp.planner.Veto): a grasp the arm cannot reach is no grasp. The hand cannot come at an
    object from beyond it, toward the robot (cheap to see), nor where the arm's IK finds no configuration for the
    pre-grasp pose; the planner then looks further down its ranking instead of offering those. With ``way_in`` (a
    put through a region's open side), a grasp whose hand would not follow the object in behind it, its approach
    within insert_max_angle_deg of the way in, is no grasp for this put either."""
    from affordkb.sim import arm

    base = env.robot_base()
    standoff = skills.p.pregrasp_standoff
    side = np.cos(np.radians(p["insert_max_angle_deg"]))

    def veto(c) -> list[str]:
        back = base[:2] - c.pose[:2, 3]
        back = back / max(float(np.linalg.norm(back)), 1e-9)
        if way_in is not None and float(c.approach @ way_in.inward) < side:
            return ["the way in (the hand would not follow the object through the open side)"]
        if float(c.approach[:2] @ back) > p["max_approach_toward_robot"]:
            return ["the arm (from beyond the object)"]
        if arm.solve_ik(env, c.pose[:3, 3] - standoff * c.approach, c.pose[:3, :3]) is None:
            return ["the arm (no IK)"]
        return []

    return veto


def _articulate(env, skills, step: Step, budget, lines: list[str], f: dict) -> str | None:
    """Opens, closes or turns the fixture state ``step.obj`` (see sim/libero/fixtures.py); why not, when it fails.
    A close is a push of the closed hand; the rest drag the handle (a knob, which the knowledge base calls
    Turnable, is turned about its axis)."""
    from affordkb.kb.namespace import AKB
    from affordkb.sim.libero import fixtures as fx

    step = Step(step.verb, fx.moving_state(env, step.obj))
    if fx.holds(env, step.obj, step.verb):
        lines.append(f"{step.verb} {step.obj}: already so (LIBERO's check)")
        return None
    try:
        art = fx.articulation(env, step.obj)
        goal = fx.target(env, art, step.verb, f["hinge_margin_rad"] if art.hinge else f["slide_margin_m"])
    except ValueError as e:
        return str(e)
    q0 = art.q(env)
    if step.verb == "close":
        pose = fx.push_pose(env, art, goal, f["push_finger_clear_m"], f["push_tilt_rad"])
        out = skills.drag_joint(skills.nearest(pose), art.pivot, art.axis, art.hinge, lambda: art.q(env), goal,
                                step.verb, plan_arm=True, push=True, above=f["push_above_m"],
                                past=f["push_past_rad"] if art.hinge else f["push_past_m"])
    else:
        grasp = skills.nearest(fx.handle_grasp(env, art, _affords(env.category_of(art.fixture), AKB.Turnable),
                                               f["knob_grip_depth_m"]))
        # A hand that took a drawer's bar from the front backs off the way it came, not up into the cabinet.
        sideways = grasp.approach[2] > -0.5
        out = skills.drag_joint(grasp, art.pivot, art.axis, art.hinge, lambda: art.q(env), goal, step.verb,
                                plan_arm=True, retreat=-f["pull_retreat_m"] * grasp.approach if sideways else None)
    lines.append(f"{step.verb} {step.obj} ({art.joint} {q0:.3f} -> {art.q(env):.3f}, target {goal:.3f}): "
                 f"{out.reason.value}{' in ' + out.detail['failed'] if out.detail.get('failed') else ''} "
                 f"({out.steps} steps)")
    if budget.succeeded_at is not None or fx.holds(env, step.obj, step.verb):
        return None
    return "step limit reached" if budget.spent else f"could not {step.verb} {step.obj}: {out.reason.value}"


def _farthest(graph, env, name: str, host: str) -> str:
    """Of the perceived objects of ``name``'s class, the one farthest (in the table's plane) from the perceived
    ``host``: where the goal puts several alike objects in one place, one that is not there yet."""
    from affordkb.sim.libero.categories import class_of

    cls, label = class_of(env.category_of(name))
    middle = {o.name: np.median(o.points, axis=0)[:2] for o in graph.objects}
    seen = [o.name for o in graph.objects if str(o.category).split("#")[-1] == cls and o.name != host]
    if not seen:
        raise LookupError(f"no perceived {label} for {name}")
    return max(seen, key=lambda n: float(np.linalg.norm(middle[n] - middle[host])))


def _spot_in_region(env, step: Step, geometries: dict, obj: str, host: str, cell: float, edge: float,
                    share: tuple[int, int]):
    """Where in the goal's region (x, y) the carried object's middle goes, and the height it is set down on. Into a
    region (In: a drawer, a compartment): its part open from above (sim/libero/fixtures.py, read from LIBERO's
    model), onto its floor; onto one (On: a stove's plate): all of it, onto the perceived host's top there. One
    object goes to the middle of those cells; ``share`` (i, n): the i-th of n alike objects the goal puts there
    ("both moka pots on the stove") goes to the i-th of n spots spread along the region's longer side (the side
    facing the robot where they are alike) as far apart as they can be with each ``edge`` inside it."""
    from affordkb.sim.libero.fixtures import open_part_of_region

    cells, top = open_part_of_region(env, step.region, cell, covered_only=step.verb == "in")
    lo, hi = cells.min(axis=0) - cell, cells.max(axis=0) + cell
    if step.verb == "on":
        pts = np.vstack([m.vertices for m in geometries[host].parts.values()])
        below = pts[np.all((pts[:, :2] >= lo) & (pts[:, :2] <= hi), axis=1)]
        top = max(top, float(below[:, 2].max())) if len(below) else top
    i, n = share
    if n == 1:
        return cells.mean(axis=0), top
    side = int(np.argmax((hi - lo) + np.array([0.0, 1e-6])))  # y where the sides are alike
    spot = cells.mean(axis=0)
    # As far apart as they can be, each middle ``edge`` inside the region (LIBERO's check wants it there).
    first, last = lo[side] + edge, hi[side] - edge
    spot[side] = first + i / (n - 1) * (last - first)
    return cells[int(np.argmin(np.linalg.norm(cells - spot, axis=1)))], top


def _one(env, scene_kb, spec, budget, method, cams, detector, skills, step: Step, goals: list[Step], lines, p):
    """One put (the goal's ``goals``, of which it is one): (picked, placed, reason or None)."""
    from affordkb.kb.params import param
    from affordkb.perception.sources import frame_from_sim
    from affordkb.sim.gripper import force_limited_grip, set_grip_force
    from affordkb.sim.identity import identify
    from affordkb.sim.oracle import outside
    from affordkb.sim.skills import Pose, Reason

    graph = scene_kb.perceive_frame(frame_from_sim(cams.render(p["camera"])), detector=detector)
    lines.append("perceived: " + ", ".join(f"{o.name} ({str(o.category).split('#')[-1]})" for o in graph.objects))
    if graph.support is not None:
        env.support_at(graph.support.z)
    obj_name, host_name = step.obj, step.host
    try:
        host = _perceived(graph, env, host_name, scene_kb, env.language, of=_nouns(env, obj_name))
        alike = [g for g in goals if g.verb == step.verb and g.host == host_name and g.obj != obj_name
                 and env.category_of(g.obj) == env.category_of(obj_name)]
        if alike:
            # "Put both moka pots on the stove": either may go first; the one not there yet is the farther one.
            obj = _farthest(graph, env, obj_name, host)
        else:
            obj = _perceived(graph, env, obj_name, scene_kb, env.language)
    except LookupError as e:
        return False, False, str(e)
    with outside("the judge: which LIBERO object each perceived one is"):
        env.judged_names = identify(env, [(o.name, str(o.category).split("#")[-1], np.median(o.points, axis=0))
                                          for o in graph.objects])
    way_in = _way_in(env, step, p["region_cell_m"])
    if isinstance(way_in, str):
        return False, False, way_in
    plan, target, _checker = scene_kb.plan(spec.task, obj, method, veto=_unreachable(env, skills, p, way_in))
    lines.append(f"plan for {obj} (the judge: {env.true_name(obj)}; the goal's: {obj_name}): {len(plan.ranked)} "
                 f"acceptable of {plan.candidates} candidates")
    if not plan.candidates:
        return False, False, (f"no grasp of the perceived {obj} fits the hand (LIBERO's objects are perceived as one "
                              "part, their body: a mug's handle is not told apart)")
    if not plan.ranked:
        return False, False, "no acceptable grasp"
    real = env.true_name(obj)
    geometries = scene_kb.scene_geometry()[0]
    held = np.vstack([m.vertices for m in target.parts.values()])
    # The highest top the carried object must clear: any perceived object's but its own.
    clear = max(float(np.vstack([m.vertices for m in g.parts.values()])[:, 2].max())
                for name, g in geometries.items() if name != obj)
    with force_limited_grip(env, param("grip_force")):
        for c in plan.ranked[:3]:
            set_grip_force(env, scene_kb.grip_force(obj, c))
            # Where the object's bottom hangs below the hand; lift it only as high as it must go to clear the rest
            # (LIBERO's step limits leave no time for our default 30 cm).
            hang = float(c.pose[2, 3]) - float(held[:, 2].min())
            lift = float(np.clip(clear + p["place_above_m"] + hang - c.pose[2, 3], p["min_lift_m"],
                                 skills.p.lift_height))
            out = skills.pick(real, Pose(c.pose[:3, 3].copy(), c.pose[:3, :3].copy()), lift_height=lift,
                              plan_arm=True)
            failed = f" in {out.detail['failed']}" if not out.ok and out.detail.get("failed") else ""
            if "pos_error" in out.detail and not out.ok:
                failed += (f", {out.detail['pos_error'] * 1000:.0f} mm and "
                           f"{np.degrees(out.detail['rot_error']):.0f} deg off")
            lines.append(f"pick with grasp {c.id} on the {c.part} (lift {lift * 100:.0f} cm): {out.reason.value}"
                         f"{failed} ({out.steps} steps)")
            if out.ok or out.steps > 0 or budget.spent:
                break  # a grasp that moved the arm has moved the scene too: the plan no longer holds
        if not out.ok:
            if budget.succeeded_at is not None:
                return True, True, None
            return False, False, "step limit reached" if budget.spent else f"pick failed: {out.reason.value}"
        # The hand keeps its turn from the grasp to the set-down, so the object's middle stays where it was from the
        # hand: that middle goes over the middle of the host as completed (the camera sees its near side).
        offset = c.pose[:2, 3] - (held.min(axis=0)[:2] + held.max(axis=0)[:2]) / 2
        if way_in is not None:
            # Through the open side, the hand behind the object: its bottom middle slides to the region's middle.
            bottom = np.array([*((held.min(axis=0)[:2] + held.max(axis=0)[:2]) / 2), held[:, 2].min()])
            inside = way_in.middle + np.array([0.0, 0.0, skills.p.place_clearance + skills.p.insert_height])
            half = float(np.max((held - bottom) @ way_in.inward))
            out = skills.slide_in(real, Pose(inside + c.pose[:3, 3] - bottom, skills.current_pose().rot),
                                  -way_in.inward, way_in.depth + half)
            lines.append(f"slide into {step.region} through its open side: {out.reason.value} ({out.steps} steps)")
        elif step.region is None:
            host_pts = np.vstack([m.vertices for m in geometries[host].parts.values()])
            lo, hi = host_pts.min(axis=0), host_pts.max(axis=0)
            middle, top, where = (lo[:2] + hi[:2]) / 2, hi[2], f"the {host}"
        else:
            try:
                together = [g for g in goals if g.verb == step.verb and g.region == step.region
                            and env.category_of(g.obj) == env.category_of(step.obj)]
                middle, top = _spot_in_region(env, step, geometries, obj, host, p["region_cell_m"],
                                              p["region_edge_m"], (together.index(step), len(together)))
            except LookupError as e:
                return True, False, str(e)
            where = f"a free spot of {step.region}"
        if way_in is None:
            over = np.array([*(middle + offset), top + p["place_above_m"] + hang])
            out = skills.place(Pose(over, skills.current_pose().rot), real)
            lines.append(f"place over {where}: {out.reason.value} ({out.steps} steps)")
    if budget.succeeded_at is not None:
        return True, True, None
    if out.reason is Reason.ABORTED and budget.spent:
        return True, False, "step limit reached"
    if not out.ok:
        return True, False, f"place failed: {out.reason.value}"
    skills.retreat()
    return True, True, None
