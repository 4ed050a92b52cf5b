"""The vocabulary's namespace and the names of graphs."""

from __future__ import annotations

from rdflib import Namespace, URIRef

AKB = Namespace("https://w3id.org/affordkb#")
SCENE_BASE = "https://w3id.org/affordkb/scene/"
KB_GRAPH_BASE = "https://w3id.org/affordkb/graph/"
PREFIXES = {
    "akb": str(AKB),
    "rdf": "http://www.w3.org/1999/02/22-rdf-syntax-ns#",
    "rdfs": "http://www.w3.org/2000/01/rdf-schema#",
    "xsd": "http://www.w3.org/2001/XMLSchema#",
    "owl": "http://www.w3.org/2002/07/owl#",
}


def scene_graph_iri(scene: str) -> URIRef:
    """The named graph of a scene id (`kitchen`); a graph IRI is returned as it is."""
    if scene.startswith(SCENE_BASE):
        return URIRef(scene)
    if not scene or any(c in scene for c in " <>\"{}|\\^`#/"):
        raise ValueError(f"scene id {scene!r} is not usable in an IRI: use letters, digits, '-', '_' or '.'")
    return URIRef(SCENE_BASE + scene)


def scene_id(graph: str) -> str:
    return graph[len(SCENE_BASE):] if graph.startswith(SCENE_BASE) else graph


def shorten(iri: str) -> str:
    """`akb:mug0` for an IRI in a known namespace, else the IRI."""
    for prefix, base in PREFIXES.items():
        if iri.startswith(base) and len(iri) > len(base):
            return f"{prefix}:{iri[len(base):]}"
    return iri
