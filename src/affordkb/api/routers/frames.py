"""POST /scenes/{id}/frames: a camera's RGB-D frame perceived into the scene, which can then be planned in.

The real robot's path: no simulator. The body is the .npz that RGBDFrame.save writes (api.frames reads it as
hostile input); perception writes the frame's scene graph into the scene as one validated transaction, and with
an on-disk store the frame is kept beside it (api.frame_files) before the answer, so that a plan after a restart
still works.
"""

from __future__ import annotations

from fastapi import APIRouter, Depends, Request, Response
from starlette.concurrency import run_in_threadpool

from affordkb.api.auth import require_token
from affordkb.api.deps import SceneId, ServiceDep
from affordkb.api.frames import FRAME_MEDIA, frame_problem, read_frame
from affordkb.api.kb_problems import kb_problem
from affordkb.api.models import FrameOut, PerceivedObjectOut
from affordkb.api.problems import Problem, problem_responses
from affordkb.api.scene_input import media_type
from affordkb.api.service import Service
from affordkb.kb.errors import KBError
from affordkb.perception.frame import FrameError

router = APIRouter(prefix="/scenes", tags=["frames"])

_FRAME_BODY = {
    "required": True,
    "content": {m: {"schema": {"type": "string", "format": "binary"}} for m in FRAME_MEDIA},
}


@router.post("/{scene}/frames", status_code=201, summary="Perceive a camera frame into the scene",
             description="The body is an RGB-D frame as the .npz that `RGBDFrame.save` writes (application/"
                         "octet-stream or application/x-npz): `depth` (H x W metres, float), `intrinsics` (3 x 3), "
                         "`extrinsics` (4 x 4 camera-to-world), and optionally `rgb` (H x W x 3 uint8), "
                         "`instance_ids` with `instance_names` (\"3=mug0\") and `part_ids` with `part_names` "
                         "(\"7=mug0/handle\"), `time`, `camera`. The scene is created when absent (201; 200 when it "
                         "is updated: its triples become the frame's scene graph). Nothing is written when anything "
                         "is wrong. Then POST /scenes/{id}/plan plans on what the frame shows. A scene made from a "
                         "built-in simulated scene answers 409: it has its own cameras.",
             openapi_extra={"requestBody": _FRAME_BODY}, response_model=FrameOut,
             responses={200: {"description": "the scene was updated", "model": FrameOut},
                        **problem_responses(400, 401, 404, 409, 413, 415, 422, 501, 503)},
             dependencies=[Depends(require_token)])
async def post_frame(request: Request, response: Response, s: ServiceDep, scene: SceneId) -> FrameOut:
    kind = media_type(request.headers.get("content-type"))
    if kind not in FRAME_MEDIA:
        raise Problem(415, "unsupported-media-type", "Unsupported media type",
                      f"Content-Type {kind or '(none)'} is not one of {', '.join(FRAME_MEDIA)}", part="Content-Type")
    s.refuse_shared("body", "scenes perceived from camera frames")
    raw = await request.body()
    # Reading, perception and the store block: off the event loop, which keeps answering meanwhile.
    return await run_in_threadpool(_perceive, s, scene, raw, response)


def _perceive(s: Service, scene: str, raw: bytes, response: Response) -> FrameOut:
    # The scene's lock for the whole request: a PATCH, DELETE, plan or another frame of this scene is wholly
    # before or after. (Not the service's creation lock: a frame scene records nothing in the shared sims file.)
    with s.scene_lock(scene):
        if s.simulated(scene):
            raise Problem(409, "simulated-scene", "The scene is simulated",
                          f"scene {scene!r} is made from a built-in simulated scene, whose own cameras perceive it; "
                          "send frames to a scene of another id", part="scene", scene=scene)
        frame = read_frame(raw, s.limits)
        created = scene not in s.ids
        try:
            p = s.frames.perceive(scene, frame, raw)
        except FrameError as e:
            raise frame_problem(e) from None
        except KBError as e:
            raise kb_problem(e, "body") from None
        s.ids.add(scene)
        graph = p.graph
        added, removed = p.written
        total = s.store.size(scene)
    if created:
        response.headers["Location"] = f"/scenes/{scene}"
    else:
        response.status_code = 200
    objects = [PerceivedObjectOut(name=o.name, category=str(o.category).split("#")[-1],
                                  confidence=round(float(o.confidence), 4), parts=[x.name for x in o.parts])
               for o in graph.objects]
    return FrameOut(id=scene, created=created, objects=objects, table=graph.support is not None,
                    skipped=list(graph.skipped), added=added, removed=removed, triples=total)
