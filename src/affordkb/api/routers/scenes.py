"""Scenes: create (RDF text, a JSON scene graph, or a built-in simulated scene), read, patch, delete."""

from __future__ import annotations

import json
import uuid

from fastapi import APIRouter, Depends, Query, Request, Response
from pydantic import ValidationError as PydanticError
from starlette.concurrency import run_in_threadpool

from affordkb.api.auth import require_token
from affordkb.api.deps import SceneDep, ServiceDep
from affordkb.api.kb_problems import kb_problem
from affordkb.api.models import SCENE_ID, BuiltinIn, PatchIn, PatchOut, SceneCreated, SceneGraphIn, SceneInfo
from affordkb.api.problems import Problem, problem_responses
from affordkb.api.scene_input import EXPORT_MEDIA, RDF_MEDIA, media_type, scene_graph_triples
from affordkb.api.service import Service
from affordkb.kb.errors import KBError, SceneExists
from affordkb.kb.store import Transaction, parse_rdf

router = APIRouter(prefix="/scenes", tags=["scenes"])
NewId = Query(None, pattern=SCENE_ID, description="the id to give the scene (default: a new one)")

_CREATE_BODY = {
    "required": True,
    "content": {
        "text/turtle": {"schema": {"type": "string"}},
        "application/ld+json": {"schema": {"type": "object"}},
        "application/n-triples": {"schema": {"type": "string"}},
        "application/json": {"schema": {"oneOf": [{"$ref": "#/components/schemas/SceneGraphIn"},
                                                  {"$ref": "#/components/schemas/BuiltinIn"}]}},
    },
}


def _json_body(raw: bytes):
    try:
        return json.loads(raw)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise Problem(400, "json-syntax", "JSON syntax error", f"body: {e}", part="body") from None


def _invalid(e: PydanticError | ValueError) -> Problem:
    if isinstance(e, PydanticError):
        errors = [{"where": "body." + ".".join(map(str, x["loc"])), "message": x["msg"]} for x in e.errors()]
        detail = "; ".join(f"{x['where']}: {x['message']}" for x in errors[:5])
        return Problem(422, "invalid-request", "Invalid scene graph", detail, part="body", errors=errors)
    return Problem(422, "invalid-request", "Invalid scene graph", f"body: {e}", part="body")


@router.get("", summary="The scenes the server holds", responses=problem_responses(503))
def list_scenes(s: ServiceDep) -> list[SceneInfo]:
    # The ids GET /scenes/{id} answers for: a built-in scene being simulated is in the store but not yet here.
    return [SceneInfo(id=i, triples=s.store.size(i), plannable=s.plannable(i)) for i in s.scene_ids()]


@router.post("", status_code=201, summary="Create a scene",
             description="The body is Turtle (text/turtle), JSON-LD (application/ld+json), N-Triples, or JSON "
                         "(application/json): a scene graph (SceneGraphIn) or a built-in simulated scene "
                         '(BuiltinIn, e.g. {"builtin": "clutter", "seed": 0}), which is simulated and perceived '
                         "and can then be planned in. Every write is validated against the shapes: nothing is "
                         "stored if any triple is wrong.",
             openapi_extra={"requestBody": _CREATE_BODY},
             responses=problem_responses(400, 401, 409, 413, 415, 422, 501, 503), dependencies=[Depends(require_token)])
async def create_scene(request: Request, response: Response, s: ServiceDep, id: str | None = NewId) -> SceneCreated:
    raw = await request.body()
    kind = media_type(request.headers.get("content-type"))
    scene = id or f"s{uuid.uuid4().hex[:12]}"
    # Parsing, the store and the simulator block: off the event loop, which keeps answering queries meanwhile.
    return await run_in_threadpool(_create_from_body, s, scene, kind, raw, response)


def _create_from_body(s: Service, scene: str, kind: str, raw: bytes, response: Response) -> SceneCreated:
    builtin: BuiltinIn | None = None
    if kind in RDF_MEDIA:
        try:
            triples = parse_rdf(data=raw.decode("utf-8"), format=RDF_MEDIA[kind])
        except UnicodeDecodeError as e:
            raise Problem(400, "rdf-syntax", "RDF syntax error", f"body: not UTF-8 ({e})", part="body") from None
        except KBError as e:
            raise kb_problem(e, "body") from None
        except Exception as e:  # noqa: BLE001 - rdflib's parsers raise many kinds on malformed input
            raise Problem(400, "rdf-syntax", "RDF syntax error", f"body: cannot read it as {RDF_MEDIA[kind]}: {e}",
                          part="body") from None
    elif kind == "application/json":
        data = _json_body(raw)
        try:
            if isinstance(data, dict) and "builtin" in data:
                builtin = BuiltinIn.model_validate(data)
                triples = []
            else:
                triples = scene_graph_triples(SceneGraphIn.model_validate(data))
        except (PydanticError, ValueError) as e:
            raise _invalid(e) from None
    else:
        raise Problem(415, "unsupported-media-type", "Unsupported media type",
                      f"Content-Type {kind or '(none)'} is not one of {', '.join([*RDF_MEDIA, 'application/json'])}",
                      part="Content-Type")
    return _create(s, scene, triples, builtin, response)


def _create(s: Service, scene: str, triples, builtin: BuiltinIn | None, response: Response) -> SceneCreated:
    if builtin is not None:
        s.refuse_shared("builtin", "scenes simulated from a built-in scene")
    with s.lock, s.scene_lock(scene):
        if s.exists(scene):
            raise kb_problem(SceneExists(scene), "id")
        if builtin is not None:
            s.simulate(scene, builtin.builtin, builtin.seed)
        else:
            tx = Transaction(scene)
            tx.clear()
            tx.add_all(triples)
            if s.shared:  # another process may make the scene meanwhile: the store's write lock decides
                tx.must_exist = False
            try:
                s.store.commit(tx, source="body")
            except KBError as e:
                raise kb_problem(e, "body") from None
        s.ids.add(scene)
    response.headers["Location"] = f"/scenes/{scene}"
    return SceneCreated(id=scene, triples=s.store.size(scene), plannable=s.plannable(scene))


@router.get("/{scene}", summary="A scene's triples, as Turtle, JSON-LD or N-Triples by Accept",
            responses={200: {"content": {m: {"schema": {"type": "string"}} for m in EXPORT_MEDIA}},
                       **problem_responses(404, 406, 503)})
def get_scene(request: Request, s: ServiceDep, scene: SceneDep) -> Response:
    accept = [media_type(a) for a in request.headers.get("accept", "text/turtle").split(",")]
    for a in accept:
        if a in EXPORT_MEDIA or a in ("*/*", "text/*", "application/*", ""):
            media = a if a in EXPORT_MEDIA else ("application/ld+json" if a == "application/*" else "text/turtle")
            return Response(s.store.export(scene, EXPORT_MEDIA[media]), media_type=media)
    raise Problem(406, "not-acceptable", "Not acceptable",
                  f"Accept: none of {', '.join(accept)} is available; ask for {', '.join(EXPORT_MEDIA)}", part="Accept")


@router.patch("/{scene}", summary="Add and remove triples in one validated transaction",
              description="For example a control step's collision-risk updates: remove the old riskScore, add the "
                          "new. Nothing changes if any triple is wrong.",
              responses=problem_responses(400, 401, 404, 409, 413, 422, 503), dependencies=[Depends(require_token)])
def patch_scene(body: PatchIn, s: ServiceDep, scene: SceneDep) -> PatchOut:
    # The scene is checked on arrival (SceneDep), before parsing; again under the scene's lock below.
    tx = Transaction(scene)
    for part, text, put in (("add", body.add, tx.add_all), ("remove", body.remove, tx.remove_all)):
        if text.strip():
            try:
                put(parse_rdf(data=text, format=body.format))
            except KBError as e:
                raise kb_problem(e, part) from None
            except Exception as e:  # noqa: BLE001 - rdflib's parsers raise many kinds on malformed input
                raise Problem(400, "rdf-syntax", "RDF syntax error", f"{part}: cannot read it as {body.format}: {e}",
                              part=part) from None
    # The check and the commit under the scene's lock: a DELETE is either wholly before (404) or after. (With a
    # shared store, a DELETE through another process too: the store checks that the scene is still there.)
    if s.shared:
        tx.must_exist = True
    with s.locked(scene):
        try:
            report = s.store.commit(tx, source="PATCH body")
        except KBError as e:
            raise kb_problem(e, "add") from None
    return PatchOut(id=scene, added=report.added, removed=report.removed, triples=report.size)


@router.delete("/{scene}", status_code=204, summary="Delete a scene",
               responses=problem_responses(401, 404, 503), dependencies=[Depends(require_token)])
def delete_scene(s: ServiceDep, scene: SceneDep) -> Response:
    with s.lock, s.locked(scene):  # checked again under the locks: a concurrent DELETE or PATCH is before or after
        sim = s.sims.pop(scene, None)
        try:
            if sim is not None:  # first: a plan still running on the simulator's thread writes its perception
                sim.close()
        finally:
            s.store.drop(scene)
            s.ids.discard(scene)
            s.record(scene, None)  # after the drop: a stale entry left by a crash is forgotten on restart
            s.frames.drop(scene)  # likewise its last frame (a frame scene's)
    return Response(status_code=204)
