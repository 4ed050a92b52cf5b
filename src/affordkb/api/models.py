"""Request and response bodies (pydantic), which also make the OpenAPI schema at /docs."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from affordkb.api.settings import Limits

_LIMITS = Limits.load()  # the schema's bounds (the running server's own come from its Settings)

SCENE_ID = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"
LOCAL_NAME = r"^[A-Za-z_][A-Za-z0-9_.-]{0,127}$"
Vector = list[float]


class Strict(BaseModel):
    # No Infinity or NaN (Python's json reads them, and 1e400 as infinity): the rules compute with these numbers.
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class PartIn(Strict):
    name: str = Field(pattern=LOCAL_NAME, description="local name, e.g. mug0_handle")
    category: str = Field(pattern=LOCAL_NAME, description="a part class of the ontology, e.g. Handle")


class ObjectIn(Strict):
    name: str = Field(pattern=LOCAL_NAME, description="local name, e.g. mug0")
    category: str = Field(pattern=LOCAL_NAME, description="an object class of the ontology, e.g. Mug")
    parts: list[PartIn] = []
    confidence: float | None = Field(None, ge=0, le=1)
    position: Vector | None = Field(None, min_length=3, max_length=3)
    dimensions: Vector | None = Field(None, min_length=3, max_length=3)
    centre_of_mass: Vector | None = Field(None, min_length=3, max_length=3)
    mass: float | None = Field(None, ge=0)


class RiskIn(Strict):
    source: str = Field(pattern=LOCAL_NAME)
    target: str = Field(pattern=LOCAL_NAME)
    risk: float = Field(ge=0)
    time: float = 0.0


class SceneGraphIn(Strict):
    """A scene graph as JSON: objects with parts, relations, affordances, collision-risk edges, the held object."""

    objects: list[ObjectIn]
    relations: list[tuple[str, str, str]] = Field([], description='[subject, relation, object], e.g. ["mug0", "on", '
                                                                  '"plate0"]')
    affordances: list[tuple[str, str]] = Field([], description='[object or part, affordance], e.g. ["mug0_handle", '
                                                                '"Graspable"]')
    risks: list[RiskIn] = []
    held: str | None = Field(None, pattern=LOCAL_NAME, description="the object the gripper holds")


class BuiltinIn(Strict):
    """A built-in simulated scene: it is simulated and perceived, and its geometry makes plans possible."""

    builtin: str = Field(description="clutter, kitchen, mug, ... (GET /health lists them)")
    seed: int = Field(0, ge=0, le=2**31 - 1)


class SceneCreated(BaseModel):
    id: str
    triples: int
    plannable: bool = Field(description="whether POST /scenes/{id}/plan can plan here (the scene has geometry)")


class PerceivedObjectOut(BaseModel):
    name: str = Field(description="the object's local name, e.g. mug0")
    category: str = Field(description="its class in the ontology, e.g. Mug")
    confidence: float
    parts: list[str] = Field(description="its perceived parts' local names, e.g. mug0_handle")


class FrameOut(BaseModel):
    """What a camera frame made of the scene."""

    id: str
    created: bool = Field(description="whether the frame created the scene (201) or updated it (200)")
    objects: list[PerceivedObjectOut]
    table: bool = Field(description="whether a table (the plane the objects stand on) was found: plans need it")
    skipped: list[str] = Field(description="detections whose label grounded onto no category, left out")
    added: int = Field(description="triples the frame's scene graph added to the scene")
    removed: int = Field(description="triples it removed")
    triples: int = Field(description="triples the scene holds now")
    plannable: bool = True


class SceneInfo(BaseModel):
    id: str
    triples: int
    plannable: bool


class PatchIn(Strict):
    """Triples to add and to remove, each as RDF text, in one validated transaction."""

    add: str = Field("", description="RDF text of the triples to add")  # bodies are bounded by max_body_bytes
    remove: str = Field("", description="RDF text of the triples to remove")
    format: Literal["turtle", "nt", "json-ld"] = "turtle"


class PatchOut(BaseModel):
    id: str
    added: int
    removed: int
    triples: int


class QueryIn(Strict):
    goal: str = Field(min_length=1, description='a Prolog goal without the full stop, e.g. "grasp_part(pouring, '
                                                'mug0, P)"')
    limit: int | None = Field(None, ge=1, description="at most this many answers")
    timeout_ms: int | None = Field(None, ge=1, description="stop the goal after this many milliseconds")


class QueryOut(BaseModel):
    variables: list[str]
    answers: list[dict[str, Any]]
    count: int
    more: bool


class PlanIn(Strict):
    task: str | None = Field(None, min_length=1, max_length=_LIMITS.max_name_chars,
                             description="pouring, cutting, pick_and_place ...")
    object: str | None = Field(None, pattern=LOCAL_NAME, description="the object to grasp, e.g. mug0")
    instruction: str | None = Field(None, min_length=1, max_length=_LIMITS.max_instruction_chars,
                                    description='instead of task and object: "pour with the mug"')
    method: Literal["full", "geometry", "collision", "com"] = "full"
    perception: Literal["perceived", "oracle"] = Field(
        "perceived", description="perceived: plan on what the camera sees (noisy depth and masks, completed "
        "observed points); oracle: on the simulator's models, an ablation")


class RiskEdgeOut(BaseModel):
    source: str
    target: str
    risk: float


class RiskOut(BaseModel):
    id: str
    edges: list[RiskEdgeOut]
    gripped: list[str]


class ReplanOut(BaseModel):
    id: str
    replan: bool
    reasons: list[dict[str, Any]]
