"""POST /scenes/{id}/plan: a grasp plan, for scenes that have geometry (made from a built-in simulated scene).

A scene posted as RDF holds what perception knew, not the shapes the sampler and the collision checker
need, so it cannot be planned in: the answer says so (409) rather than inventing geometry.
"""

from __future__ import annotations

from fastapi import APIRouter, Depends

from affordkb.api.auth import require_token
from affordkb.api.deps import PlannableSceneDep, ServiceDep
from affordkb.api.models import PlanIn
from affordkb.api.problems import Problem, problem_responses

router = APIRouter(prefix="/scenes", tags=["plans"])


def _task_object(sim, body: PlanIn) -> tuple[str, str]:
    """The task and object of the request, grounding an instruction when one is given."""
    p = sim.pipeline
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
    return body.task, body.object or p.target


@router.post("/{scene}/plan", summary="Plan a grasp for a task",
             description="Give `task` and `object` (default: the scene's target), or an `instruction` such as "
                         '"pour with the mug". Only scenes created from a built-in simulated scene '
                         '({"builtin": ...}) have the geometry a plan needs; others answer 409.',
             responses=problem_responses(401, 404, 409, 413, 422), dependencies=[Depends(require_token)])
def plan(body: PlanIn, s: ServiceDep, scene: PlannableSceneDep) -> dict:
    # The whole plan holds the scene's lock: its perception writes into the scene, and a DELETE that came
    # first has closed the simulator, so the plan finds no scene (404) rather than a closed simulator.
    with s.scene_lock(scene):
        sim = s.simulator(scene)  # checked again (404, 409) under the lock; simulated again after a restart
        return sim.run(_plan, sim, scene, body, s.limits.plan_top)


def _plan(sim, scene: str, body: PlanIn, top: int) -> dict:
    """On the scene's simulator thread: ground, perceive the risk edges from the object, plan."""
    task, obj = _task_object(sim, body)
    names = sorted(o.name for o in sim.pipeline.graph.objects) if sim.pipeline.graph else []
    if obj not in names:
        raise Problem(422, "object-not-found", "No such object",
                      f"object: no perceived object {obj!r} in scene {scene!r}; perceived: {', '.join(names)}",
                      part="object")
    sim.pipeline.perceive(target=obj)  # the risk edges from the object to grasp
    try:
        result, _target, _checker = sim.pipeline.plan(task, obj, body.method)
    except ValueError as e:  # an unknown task, named with the known ones
        raise Problem(422, "unknown-task", "Unknown task", f"task: {e}", part="task") from None
    return result.to_dict(top=top)
