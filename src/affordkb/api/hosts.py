"""The Host allow-list: a request whose Host header is not one of the server's names gets 400 problem+json.

A web page from anywhere can point its own DNS name at 127.0.0.1 (DNS rebinding) and then call this server
as if it were the page's own origin; the browser still sends the page's name in Host. Answering only the
names the server is known by stops that, also when no token is set.
"""

from __future__ import annotations

from collections.abc import Iterable

from starlette.types import ASGIApp, Receive, Scope, Send

from affordkb.api.problems import Problem, problem_response

LOOPBACK = ("localhost", "127.0.0.1", "[::1]")
WILDCARDS = ("0.0.0.0", "[::]")  # bind addresses no client uses as a name
ANY = "*"


def _has_port(name: str) -> bool:
    head, _, port = name.rpartition(":")
    return bool(head) and port.isdigit() and not name.endswith("]")


def _bracketed(name: str) -> str:
    """An IPv6 literal as Host carries it: [::1]."""
    return f"[{name}]" if name.count(":") > 1 and not name.startswith("[") else name


def host_names(bind: str, port: int, names: Iterable[str] = ()) -> frozenset[str] | None:
    """The Host headers to serve: each name, and the name with the port when it was given without one.

    Args:
        bind: the address the server listens on (a default name unless it is a wildcard such as 0.0.0.0).
        port: the port it listens on.
        names: the names given (--allowed-host); none gives the bind address and the loopback names. "*"
            serves any Host (None).
    """
    names = [n.strip().lower() for n in names if n.strip()]
    if ANY in names:
        return None
    if not names:
        names = [_bracketed(bind.lower()), *LOOPBACK]
    out: set[str] = set()
    for n in map(_bracketed, names):
        if n in WILDCARDS:
            continue
        out.add(n)
        if not _has_port(n):
            out.add(f"{n}:{port}")
    return frozenset(out)


class HostAllowList:
    """ASGI middleware: only requests whose Host header is one of `allowed` reach the app."""

    def __init__(self, app: ASGIApp, allowed: frozenset[str]) -> None:
        self.app, self.allowed = app, allowed

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":  # lifespan; the app has no websockets
            await self.app(scope, receive, send)
            return
        host = dict(scope.get("headers", ())).get(b"host", b"").decode("latin-1").strip().lower()
        if host in self.allowed:
            await self.app(scope, receive, send)
            return
        shown = repr(host[:100]) if host else "(none)"
        problem = Problem(400, "host-not-allowed", "Host not allowed",
                          f"Host: {shown} is not a name this server answers to; if it should be, start the server "
                          "with --allowed-host NAME (repeatable)", part="Host")
        await problem_response(problem, scope.get("path", ""))(scope, receive, send)
