"""Request bodies larger than limits.max_body_bytes are refused with 413, before or while they arrive."""

from __future__ import annotations

from starlette.types import ASGIApp, Receive, Scope, Send

from affordkb.api.problems import Problem, problem_response


class BodyLimit:
    """ASGI middleware: Content-Length over the limit gets 413 at once; a chunked body is counted as it comes."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app, self.max_bytes = app, max_bytes

    def _problem(self, size: str) -> Problem:
        return Problem(413, "body-too-large", "Request body too large",
                       f"the body has {size} bytes; this server takes at most {self.max_bytes}",
                       limit=self.max_bytes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        length = dict(scope.get("headers", ())).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > self.max_bytes:
            await problem_response(self._problem(length.decode()), scope.get("path", ""))(scope, receive, send)
            return
        seen = 0

        async def counted() -> dict:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_bytes:
                    raise self._problem(f"more than {self.max_bytes}")
            return message

        await self.app(scope, counted, send)
