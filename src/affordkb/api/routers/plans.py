"""POST /scenes/{id}/plan: a grasp plan, for scenes that have geometry: made from a built-in simulated scene, or
perceived from camera frames (POST /scenes/{id}/frames).

A scene posted as RDF holds what perception knew, not the shapes the sampler and the collision checker
need, so it cannot be planned in: the answer says so (409) rather than inventing geometry.
"""

from __future__ import annotations

from collections.abc import Callable

from fastapi import APIRouter, Depends

from affordkb.api.auth import require_token
from affordkb.api.deps import PlannableSceneDep, ServiceDep
from affordkb.api.frames import frame_problem
from affordkb.api.models import PlanIn
from affordkb.api.problems import Problem, problem_responses
from affordkb.api.service import Service
from affordkb.kb.answers_json import finite
from affordkb.kb.explain import show
from affordkb.kb.goals import goal
from affordkb.perception.frame import FrameError, NotPerceived

router = APIRouter(prefix="/scenes", tags=["plans"])


def _task_object(p, body: PlanIn) -> tuple[str, str]:
    """The task and object of the request, grounding an instruction when one is given."""
    if body.instruction is not None:
        ins = p.builder.grounder.instruction(body.instruction)
        if ins.task is None or ins.category is None:
            raise Problem(422, "instruction-not-grounded", "Instruction not understood",
                          f"instruction: no task and object found in {body.instruction!r} (task {ins.task}, "
                          f"object {ins.category})", part="instruction")
        try:
            obj = body.object or p.find(ins.category.term)
        except LookupError as e:
            raise Problem(422, "object-not-found", "No such object", f"instruction: {e}", part="instruction") from None
        return str(ins.task.term), obj
    if body.task is None:
        raise Problem(422, "invalid-request", "Task needed", "task: give a task (and object), or an instruction",
                      part="task")
    obj = body.object or getattr(p, "target", None)  # a simulated scene has a target; a frame scene has none
    if obj is None:
        raise Problem(422, "invalid-request", "Object needed", "object: give the object to grasp (e.g. mug0)",
                      part="object")
    return body.task, obj


@router.post("/{scene}/plan", summary="Plan a grasp for a task",
             description="Give `task` and `object` (default: a simulated scene's target), or an `instruction` such "
                         'as "pour with the mug". Scenes created from a built-in simulated scene ({"builtin": ...}) '
                         "or from camera frames (POST /scenes/{id}/frames) have the geometry a plan needs; others "
                         'answer 409, as does `"perception": "oracle"` in a frame scene (no simulator to ask).',
             responses=problem_responses(400, 401, 404, 409, 413, 422, 503), dependencies=[Depends(require_token)])
def plan(body: PlanIn, s: ServiceDep, scene: PlannableSceneDep) -> dict:
    # The whole plan holds the scene's lock: its perception writes into the scene, and a DELETE that came
    # first has closed the simulator, so the plan finds no scene (404) rather than a closed simulator.
    # (A sync route: FastAPI runs it in its thread pool, off the event loop.)
    with s.scene_lock(scene):
        s.require_plannable(scene)  # checked again (404, 409) under the lock
        if scene in s.frames:
            return _plan_frames(s, scene, body)
        sim = s.simulator(scene)  # simulated again after a restart
        return sim.run(_plan_sim, sim, scene, body, s.limits.plan_top)


def _plan_sim(sim, scene: str, body: PlanIn, top: int) -> dict:
    """On the scene's simulator thread: ground, perceive the risk edges from the object, plan."""
    def look(obj: str) -> None:
        sim.pipeline.use_perception(body.perception)
        sim.pipeline.perceive(target=obj)

    return _plan(sim.pipeline, scene, body, top, look)


def _plan_frames(s: Service, scene: str, body: PlanIn) -> dict:
    """In a frame scene: its last frame perceived again with the risk edges from the object, then the plan."""
    if body.perception == "oracle":
        raise Problem(409, "no-oracle", "No oracle in a frame scene",
                      f"perception: scene {scene!r} is made from camera frames: there is no simulator to be an oracle; "
                      'plan with "perception": "perceived"', part="perception", scene=scene)
    try:
        p = s.frames.scene(scene)  # after a restart: the frame on file, perceived again
        return _plan(p, scene, body, s.limits.plan_top, lambda obj: s.frames.look(p, p.frame, target=obj))
    except FrameError as e:
        raise frame_problem(e) from None


def _plan(p, scene: str, body: PlanIn, top: int, look: Callable[[str], None]) -> dict:
    """Ground, check the object was perceived, perceive the risk edges from it (`look`), plan."""
    task, obj = _task_object(p, body)
    names = sorted(o.name for o in p.graph.objects) if p.graph else []
    if obj not in names:
        raise Problem(422, "object-not-found", "No such object",
                      f"object: no perceived object {obj!r} in scene {scene!r}; perceived: {', '.join(names)}",
                      part="object")
    if not p.engine.query(goal("task", task), scene=scene, limit=1):  # before the work of perceiving again
        known = sorted(show(r["T"]) for r in p.engine.query("task(T)", scene=scene))
        raise Problem(422, "unknown-task", "Unknown task", f"task: unknown task {task!r}; tasks: {', '.join(known)} "
                      "(or their labels: pouring, ...)", part="task")
    try:
        look(obj)  # the risk edges from the object to grasp
    except NotPerceived as e:  # seen before, not in this look (a detector's miss, or hidden now)
        raise Problem(422, "object-not-found", "No such object", f"object: {e} (scene {scene!r}, perceived again "
                      "for the plan)", part="object") from None
    try:
        result, _target, _checker = p.plan(task, obj, body.method)
    except ValueError as e:  # an unknown task, named with the known ones
        raise Problem(422, "unknown-task", "Unknown task", f"task: {e}", part="task") from None
    except LookupError as e:  # perceived geometry missing: no table seen, or the object not among the perceived
        if "table" in str(e):
            raise Problem(422, "no-table", "No table perceived", f"frame: {e}; plans need the table the objects "
                          "stand on in view", part="frame") from None
        raise Problem(422, "object-not-found", "No such object", f"object: {e}", part="object") from None
    return finite(result.to_dict(top=top))  # a score can be NaN or infinite, which JSON cannot carry
