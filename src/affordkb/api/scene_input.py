"""Bodies of POST /scenes turned into triples: RDF text by media type, or a JSON scene graph."""

from __future__ import annotations

import re

from rdflib import RDF, XSD, Literal

from affordkb.api.models import LOCAL_NAME, SceneGraphIn
from affordkb.kb.namespace import AKB
from affordkb.kb.terms import Triple

RDF_MEDIA = {  # media type -> rdflib format
    "text/turtle": "turtle", "application/x-turtle": "turtle", "application/ld+json": "json-ld",
    "application/n-triples": "nt",
}
EXPORT_MEDIA = {"text/turtle": "turtle", "application/ld+json": "json-ld", "application/n-triples": "nt"}


def _vec(v: list[float]) -> Literal:
    return Literal(" ".join(repr(float(x)) for x in v), datatype=AKB.Vector3)


def _num(x: float) -> Literal:
    return Literal(float(x), datatype=XSD.double)


def _names(g: SceneGraphIn) -> None:
    for i, row in enumerate(g.relations):
        for j, name in enumerate(row):
            if not re.match(LOCAL_NAME, name):
                raise ValueError(f"relations[{i}][{j}] = {name!r} is not a local name ({LOCAL_NAME})")
    for i, row in enumerate(g.affordances):
        for j, name in enumerate(row):
            if not re.match(LOCAL_NAME, name):
                raise ValueError(f"affordances[{i}][{j}] = {name!r} is not a local name ({LOCAL_NAME})")


def scene_graph_triples(g: SceneGraphIn) -> list[Triple]:
    """The RDF of a JSON scene graph, in the vocabulary perception writes (perception.scene_graph).

    Raises:
        ValueError: a relation or affordance names something that is not a local name.
    """
    _names(g)
    out: list[Triple] = []
    for o in g.objects:
        s = AKB[o.name]
        out.append((s, RDF.type, AKB[o.category]))
        vectors = ((AKB.position, o.position), (AKB.dimensions, o.dimensions), (AKB.centreOfMass, o.centre_of_mass))
        for prop, v in vectors:
            if v is not None:
                out.append((s, prop, _vec(v)))
        if o.confidence is not None:
            out.append((s, AKB.confidence, _num(o.confidence)))
        if o.mass is not None:
            out.append((s, AKB.mass, _num(o.mass)))
        for p in o.parts:
            out += [(s, AKB.hasPart, AKB[p.name]), (AKB[p.name], RDF.type, AKB[p.category])]
    out += [(AKB[a], AKB[rel], AKB[b]) for a, rel, b in g.relations]
    out += [(AKB[x], AKB.affords, AKB[aff]) for x, aff in g.affordances]
    for e in g.risks:
        n = AKB[f"risk_{e.source}_{e.target}"]
        out += [(n, RDF.type, AKB.CollisionRisk), (n, AKB.source, AKB[e.source]), (n, AKB.target, AKB[e.target]),
                (n, AKB.riskScore, _num(e.risk)), (n, AKB.time, _num(e.time))]
    if g.held is not None:
        out += [(AKB.gripper0, RDF.type, AKB.Gripper), (AKB.gripper0, AKB.holds, AKB[g.held])]
    return out


def media_type(content_type: str | None) -> str:
    return (content_type or "").split(";")[0].strip().lower()
