"""Turning an object before the grasp a task needs: pick it by another part, set it down turned, grasp again.

When the planner accepts no grasp of the part a task needs where the object stands (a mug's handle walled in by
its neighbours), rules/regrasp.pl's turn_first/3 says whether the object may be picked by another part first, and
by which. Of the turns (the multiples of kb/params.ttl turn_step, about the middle of that part or about the first
grasp of it) that keep the object turn_clearance from its neighbours, the one taken is that for which the same
planner, on the object's perceived geometry turned, accepts the most grasps of the part the task needs, among those
that leave turned_part_in_sight of that part in the camera's view. The robot then picks the object by that part,
sets it down turned and lets go; the grasp it then executes is planned on what it sees after the turn, not on the
prediction.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial.transform import Rotation

from affordkb.geometry.bodies import body, min_distance
from affordkb.geometry.sight import share_in_sight
from affordkb.grasp.candidate import GraspCandidate
from affordkb.grasp.collision import CollisionChecker
from affordkb.grasp.plan import GraspPlan
from affordkb.kb.explain import render_proof
from affordkb.kb.goals import Var, goal
from affordkb.kb.namespace import AKB
from affordkb.kb.params import param
from affordkb.kb.terms import Term

PLACING = str(AKB.PickAndPlaceTask)  # the task the object is picked by to turn it


@dataclass
class Turn:
    """A turn decided on: pick ``via``'s best grasp (on ``part``), turn by ``angle``, set down, grasp again."""

    part: str  # the part it is turned by, as the planner names parts ("body")
    via: GraspPlan  # the plan of the pick that turns it (akb:PickAndPlaceTask)
    angle: float  # rad about the vertical through ``pivot``, counter-clockwise seen from above
    pivot: np.ndarray  # (x, y) on the table turned about: the middle of the part held or the first grasp's place
    predicted: GraspPlan  # the task's plan on the object as it would stand turned
    explanation: str  # why the object may be turned by that part (explain/2 of turn_first/3)

    @property
    def grasp(self) -> GraspCandidate:
        return self.via.ranked[0]

    def summary(self) -> str:
        best = self.predicted.best
        return (f"turn {self.via.object} by {np.degrees(self.angle):+.0f} deg, picked by the {self.part} (grasp "
                f"{self.grasp.id}); turned, {len(self.predicted.ranked)} grasps of the "
                f"{best.part if best else '-'} are acceptable")


def turns(step_deg: float) -> list[float]:
    """The turns tried, the smallest first: +-step, +-2 step, ... up to half a turn, which is one turn (rad)."""
    if step_deg <= 0:
        raise ValueError(f"turn_step must be above 0 deg, not {step_deg}")
    out = []
    for k in range(1, int(np.floor(180.0 / step_deg + 1e-9)) + 1):
        out += [k * step_deg] if k * step_deg >= 180.0 - 1e-9 else [k * step_deg, -k * step_deg]
    return [float(np.radians(a)) for a in out]


def turned_about(axis_xy: np.ndarray, angle: float) -> np.ndarray:
    """The 4x4 rotation by ``angle`` about the vertical through ``axis_xy``."""
    t = np.eye(4)
    t[:3, :3] = Rotation.from_euler("z", angle).as_matrix()
    centre = np.array([axis_xy[0], axis_xy[1], 0.0])
    t[:3, 3] = centre - t[:3, :3] @ centre
    return t


def plan_turn(pipe, task: str, obj: str, method: str = "full") -> tuple[Turn | None, str]:
    """The turn that frees the part ``task`` needs of ``obj`` (see the module), or None, and why not in words: the
    knowledge allows none, no grasp to turn it by is acceptable, or what ruled out each turn."""
    rows = pipe.engine.query(goal("turn_first", task, obj, Var("P")), scene=pipe.scene, limit=1).rows
    if not rows:
        return None, f"the knowledge allows no turn: turn_first({task.split('#')[-1]}, {obj}, P) is false"
    part_iri = rows[0]["P"]
    proof = pipe.engine.query(goal("explain", Term("turn_first", (task, obj, part_iri)), Var("E")),
                              scene=pipe.scene, limit=1).rows
    explanation = render_proof(proof[0]["E"]) if proof else ""
    via, _target, _checker = pipe.plan(PLACING, obj, method)
    local = str(part_iri).split("#")[-1]
    part = local[len(obj) + 1:] if local.startswith(f"{obj}_") else local  # the planner's part name ("body")
    via.ranked = [c for c in via.ranked if c.part == part]  # the part the rule allows turning it by
    if not via.ranked:
        return None, f"no grasp of the {part} to turn it by is acceptable"
    geometries, table_top = pipe.scene_geometry()
    here = geometries[obj]
    # Turned about the middle of the part it is held by (a mug about its own axis: it keeps its footprint, and only
    # its handle sweeps), or about the vertical through the first grasp of it (the object then moves aside too,
    # which frees a handle a turn in place does not). A pivot is a point of the table: the object, rigid in the
    # hand, ends where the prediction put it whichever grasp holds it.
    lo, hi = here.parts[part].bounds
    pivots = [(lo[:2] + hi[:2]) / 2, via.ranked[0].pose[:2, 3].copy()]
    neighbours = [body(n, [m.vertices for _p, m in g.all_pieces]) for n, g in geometries.items() if n != obj]
    best, ruled_out = None, {"near a neighbour": 0, "no acceptable grasp": 0, "the part out of sight": 0}
    angles = turns(param("turn_step"))
    for pivot, angle in ((pivot, angle) for pivot in pivots for angle in angles):
        moved = here.moved(turned_about(pivot, angle))
        mine = body(obj, [m.vertices for _p, m in moved.all_pieces])
        if any(min_distance(mine, n) < param("turn_clearance") for n in neighbours):
            ruled_out["near a neighbour"] += 1
            continue
        checker = CollisionChecker.from_geometries({**geometries, obj: moved}, table_top, preshape=False,
                                                   self_margin=pipe.self_margin())
        predicted = pipe.planner.plan(pipe.scene, task, moved, checker, method, explain=False)
        if not predicted.ranked:
            ruled_out["no acceptable grasp"] += 1
            continue
        if _in_sight(pipe, moved, predicted.ranked[0].part, geometries) < param("turned_part_in_sight"):
            # The grasp taken after the turn is planned on what the camera sees then, not on this prediction.
            ruled_out["the part out of sight"] += 1
            continue
        # The turn that frees the part most (the most acceptable grasps; the smaller turn of two as free): a turn
        # that frees it barely, in a prediction on perceived geometry, often frees it not at all once done.
        if best is None or len(predicted.ranked) > len(best.predicted.ranked):
            best = Turn(part, via, angle, pivot, predicted, explanation)
    why = ", ".join(f"{n} {what}" for what, n in ruled_out.items() if n)
    return best, (f"of {len(angles)} turns by {param('turn_step'):g} deg steps about {len(pivots)} pivots: "
                  f"{why or 'none ruled out'}")


def _in_sight(pipe, moved, part: str, geometries) -> float:
    """The share of the turned object's ``part`` the camera would see past its other parts and its neighbours."""
    blockers = [m.vertices for p, m in moved.all_pieces if p != part]
    blockers += [m.vertices for n, g in geometries.items() if n != moved.name for _p, m in g.all_pieces]
    return share_in_sight(moved.parts[part].vertices, pipe.frame.extrinsics[:3, 3], blockers,
                          param("line_of_sight_margin"))


def execute_turn(pipe, turn: Turn, first: bool = True, monitor: bool = True):
    """Pick the object by the turn's grasps, carry it back over where it stood turned by the turn's angle about its
    pivot, set it down there, let go and rise to the safe height. Returns (the pick's Execution, the set-down's
    Outcome or None when the pick failed).

    The first turn picks as Pipeline.execute does, resetting the scene before each next grasp; a later one picks
    where things stand (pick_in_place), since a reset would undo the turn before it."""
    from affordkb.sim.skills import Pose, flipped

    picked = (pipe.execute(turn.via, monitor=monitor) if first
              else pick_in_place(pipe, turn.via, tries=1, monitor=monitor))
    if not picked.success:
        return picked, None
    # The hand took the grasp as planned or turned 180 degrees about its approach (Skills.nearest), and the object
    # turns with the hand: turned from the planned twin, a +90 degree turn of the hand would turn the object -90.
    planned = Pose(picked.grasp_pose[:3, 3], picked.grasp_pose[:3, :3])
    hand = pipe.skills.current_pose().rot
    grasp = min((planned, flipped(planned)), key=lambda g: Rotation.from_matrix(g.rot @ hand.T).magnitude())
    t = np.eye(4)
    t[:3, :3], t[:3, 3] = grasp.rot, grasp.pos
    t = turned_about(turn.pivot, turn.angle) @ t
    down = Pose(t[:3, 3] + (0.0, 0.0, param("set_down_clearance")), t[:3, :3])
    # The skills take the simulator's name of the object for the judge's measurements (sim.identity).
    sim_name = pipe.env.true_name(turn.via.object)
    out = pipe.carry(turn.via.object, lambda sk: sk.place(down, sim_name), monitor=monitor)
    if out.ok:
        pipe.retreat(pipe.skills)
    return picked, out


def pick_in_place(pipe, plan: GraspPlan, tries: int, replan=None, monitor: bool = True):
    """Pick with ``plan`` from where things stand, never resetting the scene (Pipeline.execute resets it before each
    next attempt, which would undo a turn). A grasp no arm configuration reaches moved nothing: the next ranked one
    is tried at once, and that is not a try. After a failed try that moved, and while ``tries`` last, the hand rises,
    the scene is looked at again and ``replan()`` (None: do not) gives the next plan. Returns the last Execution,
    its log every try's."""
    from affordkb.execution.executive import Execution
    from affordkb.perception.frame import NotPerceived

    log: list[str] = []
    done = 0
    result = Execution(False, 0, None, None, "no acceptable grasp")
    while plan.ranked:
        result = pipe.execute(plan, attempts=1, monitor=monitor)
        log += [f"try {done + 1}: {line}" for line in result.log]
        if result.success:
            break
        if result.steps == 0 and len(plan.ranked) > 1:
            plan = replace(plan, ranked=plan.ranked[1:])
            continue
        done += 1
        if done == tries or replan is None:
            break
        pipe.retreat(pipe.skills)
        try:
            plan = replan()
        except NotPerceived as e:
            log.append(f"try {done + 1}: {e}")
            result = Execution(False, 0, None, None, f"{plan.object} not perceived")
            break
        if plan.best is None:
            log.append(f"try {done + 1}: no acceptable grasp where {plan.object} stands now")
            result = Execution(False, 0, None, None, "no acceptable grasp")
            break
    result.log = log
    return result
