"""The FastAPI application factory: one router per concern, the service shared through app.state."""

from __future__ import annotations

import os
from contextlib import asynccontextmanager
from functools import partial

from fastapi import FastAPI, Request
from starlette.types import ASGIApp, Receive, Scope, Send

from affordkb import __version__
from affordkb.api import docs, problems
from affordkb.api.body_limit import BodyLimit
from affordkb.api.hosts import HostAllowList
from affordkb.api.kb_problems import kb_problem
from affordkb.api.models import BuiltinIn, SceneGraphIn
from affordkb.api.query_path import QueryShortPath
from affordkb.api.routers import frames, health, plans, queries, risk, scenes
from affordkb.api.service import Service
from affordkb.api.settings import Settings
from affordkb.kb.engine import PrologEngine
from affordkb.kb.errors import KBError

DESCRIPTION = """Grasp plans and sandboxed knowledge queries over affordkb's scene graphs.

Scenes are named graphs of RDF (the akb: vocabulary), validated on every write and mirrored into
SWI-Prolog. Errors are `application/problem+json` naming the part of the request at fault.
"""
SETTINGS_ENV = "AFFORDKB_SERVE_SETTINGS"  # Settings.to_json(), for the worker processes of `serve --workers N`


def create_app(settings: Settings | None = None, engine: PrologEngine | None = None) -> FastAPI:
    """The service's app. The store opens here (with `settings.store`, on disk) and closes at shutdown."""
    settings = settings or Settings()
    service = Service(settings, engine)

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        yield
        service.close()

    app = App(title="affordkb", version=__version__, description=DESCRIPTION, lifespan=lifespan,
              docs_url=None, redoc_url=None)  # docs.install serves them from local files
    app.state.service = service
    problems.install(app)
    docs.install(app)

    @app.exception_handler(KBError)
    async def _kb_error(request: Request, exc: KBError):
        # A store or engine error that a route did not turn into its own problem (a query of /risk that hits
        # a limit ...): still the client's problem, named as well as the error can.
        problem = kb_problem(exc, "request")
        return problems.problem_response(problem, request.url.path, problem.headers)  # Retry-After of a 503

    for r in (health.router, scenes.router, frames.router, queries.router, plans.router, risk.router):
        app.include_router(r)
    limits = settings.limits
    app.add_middleware(BodyLimit, max_bytes=limits.max_body_bytes,
                       max_frame_bytes=max(limits.max_frame_body_bytes, limits.max_body_bytes))
    if settings.allowed_hosts is not None:  # added last: the outermost check, before a body is read
        app.add_middleware(HostAllowList, allowed=settings.allowed_hosts)
    app.openapi = lambda: _openapi(app)
    app.short_path = QueryShortPath(partial(FastAPI.__call__, app), service)
    return app


class App(FastAPI):
    """FastAPI, with the plain requests of POST /scenes/{id}/query answered before its middleware stack
    (api.query_path): the service's hot path. Every other request, and every request that is not plainly good,
    goes through the stack as before."""

    short_path: ASGIApp | None = None

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if self.short_path is None:
            await super().__call__(scope, receive, send)
        else:
            await self.short_path(scope, receive, send)


def create_app_from_environment() -> FastAPI:
    """The app of one worker process of `affordkb serve --workers N` (uvicorn's factory: each worker calls it and
    builds its own service, Prolog engine and mirror), from the settings the command put in the environment."""
    text = os.environ.get(SETTINGS_ENV)
    if not text:
        raise RuntimeError(f"${SETTINGS_ENV} is not set: `affordkb serve` sets it for its workers")
    return create_app(Settings.from_json(text))


def _openapi(app: FastAPI) -> dict:
    """FastAPI's schema, plus the JSON bodies of POST /scenes (read by hand: the body's kind depends on its
    media type, so FastAPI does not see these models)."""
    if app.openapi_schema is None:
        from fastapi.openapi.utils import get_openapi

        schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        for model in (SceneGraphIn, BuiltinIn):
            js = model.model_json_schema(ref_template="#/components/schemas/{model}")
            components.update(js.pop("$defs", {}))
            components[model.__name__] = js
        app.openapi_schema = schema
    return app.openapi_schema
