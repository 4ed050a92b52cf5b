"""What routes share, as typed dependencies: the service, a scene that exists, a scene that can be planned in.

A route takes them as parameters (`s: ServiceDep, scene: SceneDep`) instead of reaching into app.state and
checking the scene itself. The checks here are made on arrival; a route that writes checks again under the
scene's lock (`with s.locked(scene)`), where a DELETE is either wholly before it or after.

Async on purpose: a sync dependency would cost every request a hop through the thread pool, and these only
read the service's set of ids (never waiting for the store's lock). With a shared store the check asks the store
(and may fetch the scene into this process's mirror), which blocks: that one goes through the thread pool.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Path, Request
from starlette.concurrency import run_in_threadpool

from affordkb.api.models import SCENE_ID
from affordkb.api.service import Service

SceneId = Annotated[str, Path(pattern=SCENE_ID, description="the scene's id", examples=["kitchen"])]


async def get_service(request: Request) -> Service:
    """The app's one service (create_app puts it in app.state)."""
    return request.app.state.service


ServiceDep = Annotated[Service, Depends(get_service)]


async def existing_scene(s: ServiceDep, scene: SceneId) -> str:
    """The id of the path's scene; 404 when the server holds no such scene."""
    if s.shared:
        await run_in_threadpool(s.require, scene)
    else:
        s.require(scene)
    return scene


SceneDep = Annotated[str, Depends(existing_scene)]


async def plannable_scene(s: ServiceDep, scene: SceneDep) -> str:
    """The id of the path's scene, which has the geometry a plan needs; 404 as SceneDep, else 409 for RDF only."""
    s.require_geometry(scene)  # SceneDep checked that the scene exists
    return scene


PlannableSceneDep = Annotated[str, Depends(plannable_scene)]
