"""Knowledge-base errors as problems: what the client sent, and what was wrong with it."""

from __future__ import annotations

from affordkb.api.problems import Problem
from affordkb.kb.errors import (
    KBError,
    LoadError,
    QueryError,
    SceneExists,
    SceneMissing,
    StoreUnavailable,
    ValidationError,
    WriteConflict,
)

# Query error kinds (akb_bridge:error_kind/3) -> HTTP status and problem type.
QUERY_PROBLEMS = {
    "refused": (403, "refused-goal", "Goal refused by the sandbox"),
    "syntax": (400, "goal-syntax", "Goal syntax error"),
    "unknown_predicate": (400, "unknown-predicate", "Unknown predicate"),
    "time_limit": (422, "time-limit", "Time limit exceeded"),
    "inference_limit": (422, "inference-limit", "Inference limit exceeded"),
    "resource_error": (422, "resource-limit", "Memory limit exceeded"),
}


def kb_problem(e: KBError, part: str) -> Problem:
    """A Problem for a store or query error; `part` names the part of the request at fault (body, goal ...)."""
    if isinstance(e, ValidationError):
        violations = [{"focus": v.focus, "path": v.path, "value": v.value, "message": v.message} for v in e.violations]
        return Problem(422, "invalid-triples", "The triples break the shapes",
                       f"{part}: {len(violations)} violation(s), nothing was written: {e.violations[0]}",
                       part=part, violations=violations[:100])
    if isinstance(e, LoadError):
        return Problem(400, "rdf-syntax", "RDF syntax error", f"{part}: {e}", part=part)
    if isinstance(e, SceneMissing):  # a shared store's other process deleted it first
        return Problem(404, "scene-not-found", "No such scene", f"there is no scene {e.scene!r}; POST /scenes makes "
                       "one", scene=e.scene)
    if isinstance(e, SceneExists):
        return Problem(409, "scene-exists", "Scene exists", f"id: a scene {e.scene!r} exists already; PATCH or "
                       "DELETE it", part="id", scene=e.scene)
    if isinstance(e, WriteConflict):
        return Problem(409, "write-conflict", "The scene changed under the write", f"{part}: {e}", part=part,
                       headers={"Retry-After": str(e.retry_after_s)})
    if isinstance(e, StoreUnavailable):
        return Problem(503, "store-unavailable", "The shared store is unavailable", f"{part}: {e}; nothing was "
                       "acknowledged", part=part, headers={"Retry-After": str(e.retry_after_s)})
    if isinstance(e, QueryError):
        status, kind, title = QUERY_PROBLEMS.get(e.kind, (400, "query-error", "Query error"))
        extra = {k: v for k, v in e.details.items() if isinstance(v, (str, int, float, bool))}
        return Problem(status, kind, title, f"{part}: {e.message}", part=part, error=e.kind, **extra)
    return Problem(422, "kb-error", "The knowledge base refused the change", f"{part}: {e}", part=part)
