"""The bearer token: with `--token`, every write and query needs it (reads of /health and /docs do not)."""

from __future__ import annotations

import hmac
from typing import Annotated

from fastapi import Depends
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from affordkb.api.deps import ServiceDep
from affordkb.api.problems import Problem

# async: a sync dependency would cost every request a hop through the thread pool.

_bearer = HTTPBearer(auto_error=False, description="needed when the server runs with --token")


Credentials = Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]


async def require_token(s: ServiceDep, cred: Credentials) -> None:
    token = s.settings.token
    if token is None:
        return
    if cred is None:
        raise Problem(401, "unauthorized", "Token needed", "this server needs `Authorization: Bearer <token>`")
    if not hmac.compare_digest(cred.credentials.encode(), token.encode()):  # constant time: no timing oracle
        raise Problem(401, "unauthorized", "Wrong token", "the bearer token is not this server's")
