"""Request bodies larger than limits.max_body_bytes are refused with 413, before or while they arrive.

A frame (POST /scenes/{id}/frames: depth, colour and segmentation of up to limits.max_frame_pixels pixels) has
a limit of its own, limits.max_frame_body_bytes.
"""

from __future__ import annotations

import re

from starlette.types import ASGIApp, Receive, Scope, Send

from affordkb.api.problems import Problem, problem_response

FRAMES_PATH = re.compile(r"^/scenes/[^/]+/frames/?$")


class BodyLimit:
    """ASGI middleware: Content-Length over the limit gets 413 at once; a chunked body is counted as it comes."""

    def __init__(self, app: ASGIApp, max_bytes: int, max_frame_bytes: int | None = None) -> None:
        self.app, self.max_bytes = app, max_bytes
        self.max_frame_bytes = max_bytes if max_frame_bytes is None else max_frame_bytes

    def _problem(self, size: str, limit: int) -> Problem:
        return Problem(413, "body-too-large", "Request body too large",
                       f"the body has {size} bytes; this server takes at most {limit}", limit=limit)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        limit = self.max_frame_bytes if FRAMES_PATH.match(scope.get("path", "")) else self.max_bytes
        length = dict(scope.get("headers", ())).get(b"content-length")
        if length is not None and length.isdigit() and int(length) > limit:
            await problem_response(self._problem(length.decode(), limit), scope.get("path", ""))(scope, receive, send)
            return
        seen = 0

        async def counted() -> dict:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > limit:
                    raise self._problem(f"more than {limit}", limit)
            return message

        await self.app(scope, counted, send)
