"""RFC 9457 problem details: every error the service returns is application/problem+json naming what was wrong."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

PROBLEM_TYPE = "https://w3id.org/affordkb/problems/"
MEDIA_TYPE = "application/problem+json"
log = logging.getLogger("affordkb.api")


class Problem(Exception):
    """An error for the client: `kind` names the problem type, `detail` says what to change."""

    def __init__(self, status: int, kind: str, title: str, detail: str, *, headers: dict[str, str] | None = None,
                 **extra: Any) -> None:
        super().__init__(detail)
        self.status, self.kind, self.title, self.detail, self.extra = status, kind, title, detail, extra
        self.headers = headers  # sent with the response (Retry-After ...)

    def body(self, instance: str = "") -> dict[str, Any]:
        out = {"type": PROBLEM_TYPE + self.kind, "title": self.title, "status": self.status, "detail": self.detail}
        if instance:
            out["instance"] = instance
        out.update(self.extra)
        return out


def problem_response(p: Problem, instance: str = "", headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(p.body(instance), status_code=p.status, media_type=MEDIA_TYPE, headers=headers)


# The problem object for OpenAPI: every documented error response has this shape.
PROBLEM_SCHEMA = {
    "type": "object",
    "required": ["type", "title", "status", "detail"],
    "properties": {"type": {"type": "string"}, "title": {"type": "string"}, "status": {"type": "integer"},
                   "detail": {"type": "string"}, "instance": {"type": "string"}},
    "additionalProperties": True,
}


# What each error status means on this service, for the OpenAPI document.
_MEANS = {
    400: "malformed request (syntax, a body that cannot be read), or a Host this server does not answer",
    401: "no bearer token, or a wrong one",
    403: "the goal calls a predicate outside the sandbox's allow-list",
    404: "no such scene",
    406: "none of the Accept media types is available",
    409: "the scene exists already, changed under the write, or is not of the kind the request needs (a scene "
         "without geometry to plan in, a simulated scene sent a camera frame)",
    413: "the body is larger than the server takes",
    415: "the body's media type is not one this route reads",
    422: "the request is well formed but wrong: the body names what",
    501: "not available on this server: no simulator or perception installed, or a shared store",
    503: "the engine's queue is full or the shared store does not answer; Retry-After says when to try again",
    504: "the engine did not answer in time",
}


def problem_responses(*statuses: int) -> dict[int | str, dict[str, Any]]:
    """OpenAPI `responses` for a route that can answer these error statuses, each as problem details."""
    content = {MEDIA_TYPE: {"schema": PROBLEM_SCHEMA}}
    return {s: {"description": "problem details: " + _MEANS[s], "content": content} for s in statuses}


def install(app: FastAPI) -> None:
    """Turn our Problems, FastAPI's validation errors and Starlette's HTTP errors into problem+json; input nested
    past Python's recursion limit into 400; anything else into 500 "internal-error" (a bug: it is logged)."""

    @app.exception_handler(Problem)
    async def _problem(request: Request, exc: Problem):
        headers = exc.headers or ({"WWW-Authenticate": "Bearer"} if exc.status == 401 else None)
        return problem_response(exc, request.url.path, headers)

    @app.exception_handler(RecursionError)
    async def _too_deep(request: Request, exc: RecursionError):
        # Only input makes Python recurse this deep here: a JSON body read by json.loads, or RDF handed to a
        # recursive parser. The request is at fault, not the server.
        return problem_response(_nested_too_deep(), request.url.path)

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception):
        # Starlette raises the exception again once this answer is sent, so the server logs its traceback;
        # the line here ties that traceback to the request.
        log.error("internal error answering %s %s: %s: %s", request.method, request.url.path, type(exc).__name__, exc)
        return problem_response(Problem(500, "internal-error", "Internal error",
                                        "the server failed on this request; this is a bug in affordkb, logged on "
                                        "the server"), request.url.path)

    @app.exception_handler(RequestValidationError)
    async def _invalid(request: Request, exc: RequestValidationError):
        errors = [{"where": ".".join(str(x) for x in e.get("loc", ())), "message": e.get("msg", "")}
                  for e in exc.errors()]
        detail = "; ".join(f"{e['where']}: {e['message']}" for e in errors[:5]) or "invalid request"
        return problem_response(Problem(422, "invalid-request", "Invalid request", detail, errors=errors),
                                request.url.path)

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        if isinstance(exc.__cause__, RecursionError):  # FastAPI's "error parsing the body": too deep for json
            return problem_response(_nested_too_deep(), request.url.path)
        kind = {404: "not-found", 405: "method-not-allowed"}.get(exc.status_code, "http-error")
        return problem_response(Problem(exc.status_code, kind, str(exc.detail), str(exc.detail)), request.url.path,
                                getattr(exc, "headers", None))  # e.g. 405's Allow


def _nested_too_deep() -> Problem:
    return Problem(400, "nested-too-deep", "Input nested too deeply",
                   "body: its JSON (or RDF) nests objects and arrays inside each other deeper than this server "
                   "reads; flatten it (scene graphs need a few levels)", part="body")
