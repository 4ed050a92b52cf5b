"""Triples whose terms a store must hand back exactly: what the on-disk and the shared store tests both write."""

from __future__ import annotations

from rdflib import RDF, Literal, URIRef
from rdflib.namespace import XSD

from affordkb.kb.namespace import AKB

RDFS_LABEL = URIRef("http://www.w3.org/2000/01/rdf-schema#label")
MUG = [
    (AKB.mug0, RDF.type, AKB.Mug),
    (AKB.mug0, AKB.hasPart, AKB.mug0_handle),
    (AKB.mug0_handle, RDF.type, AKB.Handle),
    (AKB.mug0, AKB.mass, Literal(0.35)),
]


def edge(b, score: str) -> list:  # noqa: ANN001 - a blank node (or IRI) naming the risk edge
    """A collision-risk edge of the mug onto itself, named ``b``, with a score of that lexical form."""
    return [(b, RDF.type, AKB.CollisionRisk), (b, AKB.source, AKB.mug0), (b, AKB.target, AKB.mug0),
            (b, AKB.riskScore, Literal(score, datatype=XSD.double))]


def tricky(a, b) -> list:  # noqa: ANN001 - two blank nodes
    """The mug, two risk edges named by blank nodes ``a`` and ``b``, and literals that must survive exactly: a
    language tag, escapes and control characters, a custom datatype, an integer and a boolean."""
    return MUG + edge(a, "0.85") + edge(b, "0.5") + [
        (AKB.mug0, RDFS_LABEL, Literal("tasse à café", lang="fr")),
        (AKB.mug0, URIRef("http://www.w3.org/2000/01/rdf-schema#comment"),
         Literal('say "hi"\nnew line \\ ok \\u0041 \x00 \x7f \t\r')),
        (AKB.mug0, AKB.centreOfMass, Literal("0 0 0.05", datatype=AKB.Vector3)),
        (AKB.mug0, URIRef("http://example.org/x#count"), Literal(3)),
        (AKB.mug0, URIRef("http://example.org/x#ok"), Literal(True)),
    ]
