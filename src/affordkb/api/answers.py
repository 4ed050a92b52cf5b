"""Prolog answers as JSON: each value tagged with its kind, so a client never confuses an IRI with a string."""

from __future__ import annotations

from typing import Any

from rdflib import BNode, Literal, URIRef

from affordkb.kb.engine import Answers
from affordkb.kb.terms import Term


def json_value(v: Any) -> Any:
    """IRI -> {"iri"}, blank node -> {"bnode"}, literal -> {"literal", "datatype", "lang"},
    compound -> {"functor", "args"}; numbers, strings, booleans, lists and null stay as they are."""
    if isinstance(v, URIRef):
        return {"iri": str(v)}
    if isinstance(v, BNode):
        return {"bnode": str(v)}
    if isinstance(v, Literal):
        return {"literal": str(v), "datatype": str(v.datatype) if v.datatype else None, "lang": v.language}
    if isinstance(v, Term):
        return {"functor": v.name, "args": [json_value(a) for a in v.args]}
    if isinstance(v, list):
        return [json_value(x) for x in v]
    if isinstance(v, float) and (v != v or v in (float("inf"), float("-inf"))):
        return str(v)  # JSON has no NaN or infinity
    return v


def answers_json(a: Answers) -> dict[str, Any]:
    return {"variables": a.variables, "answers": [{k: json_value(v) for k, v in row.items()} for row in a.rows],
            "count": len(a.rows), "more": a.more}
