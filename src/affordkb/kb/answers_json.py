"""JSON as affordkb prints and serves it: Prolog answers with each value tagged by its kind, and never NaN.

One shape for the CLI (`affordkb query --json`) and HTTP (POST /scenes/{id}/query): ``{"variables", "answers",
"count", "more"}`` with an IRI as ``{"iri": ...}``, so a client never confuses an IRI with a string. JSON has no
NaN or infinity: a non-finite float is written as the string Python spells it ("nan", "inf", "-inf"), here and
in every other document `dumps` writes (plans, run summaries, poses).
"""

from __future__ import annotations

import json
import math
from typing import TYPE_CHECKING, Any

from rdflib import BNode, Literal, URIRef

from affordkb.kb.terms import Term

if TYPE_CHECKING:
    from affordkb.kb.engine import Answers


def json_value(v: Any) -> Any:
    """IRI -> {"iri"}, blank node -> {"bnode"}, literal -> {"literal", "datatype", "lang"},
    compound -> {"functor", "args"}; numbers, strings, booleans, lists and null stay as they are,
    but for a non-finite float, which becomes its name as a string."""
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
    return finite(v)


def answers_json(a: Answers) -> dict[str, Any]:
    """The answers of a goal as the HTTP /query response (QueryOut) and `affordkb query --json` give them."""
    return {"variables": a.variables, "answers": [{k: json_value(v) for k, v in row.items()} for row in a.rows],
            "count": len(a.rows), "more": a.more}


def finite(x: Any) -> Any:
    """x with every non-finite float replaced by its name ("nan", "inf", "-inf"), through dicts, lists and tuples;
    numpy scalars and arrays become Python numbers and lists."""
    if isinstance(x, float):
        return x if math.isfinite(x) else str(x)
    if isinstance(x, dict):
        return {k: finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [finite(v) for v in x]
    if hasattr(x, "tolist") and type(x).__module__ == "numpy":  # numpy scalar or array, without importing numpy
        return finite(x.tolist())
    return x


def dumps(x: Any, indent: int | None = 2) -> str:
    """x as JSON text with no NaN or Infinity in it (see `finite`); what every `--json` prints."""
    return json.dumps(finite(x), indent=indent, allow_nan=False)
