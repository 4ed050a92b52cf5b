"""POST /scenes/{id}/query: a Prolog goal from a client, run under library(sandbox) with limits."""

from __future__ import annotations

import asyncio
from typing import Any

from fastapi import APIRouter, Depends
from fastapi.responses import JSONResponse

from affordkb.api.answers import answers_json
from affordkb.api.auth import require_token
from affordkb.api.deps import SceneDep, ServiceDep
from affordkb.api.kb_problems import kb_problem
from affordkb.api.models import QueryIn, QueryOut
from affordkb.api.problems import Problem, problem_responses
from affordkb.api.service import Service
from affordkb.kb.errors import EngineBusy, KBError, QueryError

router = APIRouter(prefix="/scenes", tags=["queries"])


@router.post("/{scene}/query", summary="Prove a goal in the scene (sandboxed)",
             description="The goal sees the scene's graph and the knowledge graphs, and may call SWI-Prolog's safe "
                         "built-ins and affordkb's read-only entry points (grasp_part/3, forbidden_part/3, "
                         "collision_risk/3, replan_needed/2, explain/2 ...). Files, shell, network, halt, changes "
                         "to the database or the rules, and output are refused (403, saying why); a goal that runs "
                         "past its time, inference or memory limit is stopped (422).",
             response_model=QueryOut, responses=problem_responses(400, 401, 403, 404, 413, 422, 503, 504),
             dependencies=[Depends(require_token)])
async def query(body: QueryIn, s: ServiceDep, scene: SceneDep) -> JSONResponse:
    return answer_response(await answer(s, scene, body))


def answer_response(answers: dict[str, Any]) -> JSONResponse:
    """The response of answer()'s answers: already the shape of QueryOut, so not validated again."""
    try:
        return JSONResponse(answers)
    except RecursionError:  # the JSON encoder, on an answer nested past Python's limit
        raise too_deep() from None


def too_deep() -> Problem:
    return kb_problem(QueryError("resource_error", "an answer is nested too deeply to be sent as JSON"), "goal")


async def answer(s: Service, scene: str, body: QueryIn) -> dict[str, Any]:
    """The answers (QueryOut's shape) of a sandboxed goal in a scene the server holds; Problem for the client's
    errors. The route above and the fast path (api.query_path) both answer through it."""
    lim = s.limits
    if len(body.goal) > lim.max_goal_chars:
        raise Problem(413, "goal-too-long", "Goal too long",
                      f"goal: {len(body.goal)} characters; at most {lim.max_goal_chars}", part="goal")
    limit = min(body.limit or lim.query_answers_default, lim.query_answers_max)
    timeout_ms = min(body.timeout_ms or lim.query_timeout_ms_default, lim.query_timeout_ms_max)
    goal = body.goal.strip().removesuffix(".")
    # Awaited on the event loop: no worker thread waits while the engine proves the goal. The queue bound
    # answers a burst of slow goals with 503 at once, instead of making every later client (and the store's
    # writes, which are never refused) wait behind it.
    try:
        future = s.engine.submit_query(
            goal, scene=scene, limit=limit, time_limit=timeout_ms / 1000, inference_limit=lim.query_inference_limit,
            sandboxed=True, text_limit=lim.query_text_limit_chars, stack_limit=lim.query_stack_limit_bytes,
            queue_max=lim.engine_queue_max)
    except EngineBusy as e:
        raise Problem(503, "engine-busy", "The engine is busy",
                      f"goal: {e.waiting} goals wait for the engine already (at most {e.limit}); try again in "
                      f"{lim.engine_busy_retry_after_s} s", part="goal",
                      headers={"Retry-After": str(lim.engine_busy_retry_after_s)}) from None
    try:
        # A backstop past Prolog's own time limit, for what that limit cannot interrupt (C code): the client hears
        # back, and a goal still waiting in the engine's queue is dropped.
        reply = await asyncio.wait_for(asyncio.wrap_future(future), (timeout_ms + lim.query_backstop_ms) / 1000)
    except asyncio.TimeoutError:
        raise Problem(504, "engine-timeout", "The engine did not answer in time",
                      f"goal: no answer within {timeout_ms + lim.query_backstop_ms} ms (the engine is busy or the "
                      "goal ran where its time limit cannot stop it); try again later", part="goal") from None
    except QueryError as e:
        raise kb_problem(e, "goal") from None
    except KBError as e:  # the bridge itself raised, e.g. it could not write an answer as JSON: the goal's answer
        raise kb_problem(QueryError("unreadable_answer", f"the engine could not send the answers: {e}"),
                         "goal") from None
    try:
        return answers_json(s.engine.answers(reply))  # an answer Python cannot read (too many digits, too deep): 4xx
    except QueryError as e:
        raise kb_problem(e, "goal") from None
    except RecursionError:  # answers_json, on an answer nested past Python's limit
        raise too_deep() from None
