"""POST /scenes/{id}/query on a short path: the plain request answered before FastAPI's middleware, routing and
dependency solving, which cost the event loop more time than the rest of the request together.

The short path takes only a request whose every part is already known good: a Host the server answers (when it
checks), a scene id of the right form that the server holds, `Content-Type: application/json` with a
Content-Length within the body limit, the bearer token as the usual client sends it when the server has one, and
a JSON body that QueryIn accepts. It then answers through the route's own function (routers.queries.answer: the
same limits, sandbox, queue bound, problems). Any other request goes on to the app untouched (its body replayed
when it was read), so that every error is the app's own: a 400 for the Host, 404, 401, 413, 415 or 422 says word
for word what it said before.
"""

from __future__ import annotations

import hmac
import json
import logging
import re
from typing import Any

from pydantic import ValidationError
from starlette.responses import Response
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from affordkb.api.kb_problems import kb_problem
from affordkb.api.models import SCENE_ID, QueryIn
from affordkb.api.problems import Problem, problem_response
from affordkb.api.routers.queries import answer, too_deep
from affordkb.api.service import Service
from affordkb.kb.errors import KBError

QUERY_PATH = re.compile(r"/scenes/(" + SCENE_ID.strip("^$") + r")/query\Z")
JSON_TYPES = (b"application/json", b"application/json; charset=utf-8")
JSON_HEADER = (b"content-type", b"application/json")  # as JSONResponse sends it
log = logging.getLogger("affordkb.api")


class QueryShortPath:
    """An ASGI app that answers the plain POST /scenes/{id}/query itself and passes every other request to `app`
    (the FastAPI app's own middleware stack)."""

    def __init__(self, app: ASGIApp, service: Service) -> None:
        self.app, self.service = app, service
        settings = service.settings
        self.authorization = None if settings.token is None else b"Bearer " + settings.token.encode()
        self.hosts = settings.allowed_hosts
        self.max_body = settings.limits.max_body_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "POST" or self.service.shared:
            await self.app(scope, receive, send)
            return
        m = QUERY_PATH.match(scope["path"])
        if m is None or m.group(1) not in self.service.ids:
            await self.app(scope, receive, send)
            return
        ctype = length = auth = host = None
        for k, v in scope["headers"]:
            if k == b"content-type":
                ctype = v.lower()
            elif k == b"content-length":
                length = v
            elif k == b"authorization":
                auth = v
            elif k == b"host":
                host = v
        if (ctype not in JSON_TYPES or length is None or not length.isdigit() or int(length) > self.max_body
                or (self.hosts is not None
                    and (host is None or host.decode("latin-1").strip().lower() not in self.hosts))
                or (self.authorization is not None
                    and (auth is None or not hmac.compare_digest(auth, self.authorization)))):
            await self.app(scope, receive, send)
            return
        # The body: its Content-Length is within the limit, and the server reads no more than that.
        messages: list[Message] = []
        chunks: list[bytes] = []
        while True:
            message = await receive()
            messages.append(message)
            if message["type"] != "http.request":
                await self.app(scope, replay(messages, receive), send)
                return
            chunks.append(message.get("body", b""))
            if not message.get("more_body", False):
                break
        body = _query_in(b"".join(chunks))
        if body is None:  # not what QueryIn takes: the route says why
            await self.app(scope, replay(messages, receive), send)
            return
        response = await self._answer(m.group(1), body, scope["path"])
        if isinstance(response, bytes):
            await send({"type": "http.response.start", "status": 200,
                        "headers": [(b"content-length", str(len(response)).encode()), JSON_HEADER]})
            await send({"type": "http.response.body", "body": response})
        else:
            await response(scope, receive, send)

    async def _answer(self, scene: str, body: QueryIn, path: str) -> bytes | Response:
        """The answers as the JSON text JSONResponse would send, or the response of a problem."""
        try:
            content = await answer(self.service, scene, body)
            try:
                return json.dumps(content, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode()
            except RecursionError:
                raise too_deep() from None
        except Problem as p:  # as the app's handler of Problem answers it
            return problem_response(p, path, p.headers)
        except KBError as e:  # as the app's handler of KBError (an engine closed under the request ...)
            p = kb_problem(e, "request")
            return problem_response(p, path, p.headers)
        except Exception as e:  # as the app's handler of a bug: logged, 500
            log.error("internal error answering POST %s: %s: %s", path, type(e).__name__, e)
            return problem_response(Problem(500, "internal-error", "Internal error",
                                            "the server failed on this request; this is a bug in affordkb, logged on "
                                            "the server"), path)


def _query_in(raw: bytes) -> QueryIn | None:
    """The body as QueryIn, or None when it is not plainly one (the route then reads it and says what is wrong)."""
    try:
        data: Any = json.loads(raw)
    except (ValueError, RecursionError):  # not JSON, not UTF-8, nested too deeply
        return None
    if type(data) is not dict:
        return None
    try:
        return QueryIn.model_validate(data)
    except ValidationError:
        return None


def replay(messages: list[Message], receive: Receive) -> Receive:
    """A receive that gives the messages already read again, then those still to come."""
    pending = list(messages)

    async def again() -> Message:
        return pending.pop(0) if pending else await receive()

    return again
