"""Terms crossing between rdflib and Prolog: N-Triples out, tagged JSON back in."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

from rdflib import BNode, Literal, URIRef
from rdflib.namespace import XSD
from rdflib.term import Node

Triple = tuple[Node, Node, Node]

_NUMERIC = {
    str(XSD.double), str(XSD.float), str(XSD.decimal), str(XSD.integer), str(XSD.int), str(XSD.long),
    str(XSD.short), str(XSD.nonNegativeInteger), str(XSD.positiveInteger), str(XSD.nonPositiveInteger),
    str(XSD.negativeInteger), str(XSD.unsignedInt), str(XSD.unsignedLong),
}
_ESCAPES = str.maketrans({"\\": "\\\\", '"': '\\"', "\n": "\\n", "\r": "\\r",
                          **{chr(i): f"\\u{i:04X}" for i in range(32) if chr(i) not in "\n\r"},
                          "\x7f": "\\u007F"})


@dataclass(frozen=True)
class Term:
    """A Prolog compound term that is not RDF: `risk(Target, 0.85, 0.8)` is Term("risk", (...))."""

    name: str
    args: tuple[Any, ...]

    def __str__(self) -> str:
        return f"{self.name}({', '.join(map(str, self.args))})"


def nt_term(t: Node) -> str:
    """One RDF term in N-Triples syntax."""
    if isinstance(t, URIRef):
        return f"<{t}>"
    if isinstance(t, BNode):
        return f"_:{t}"
    if isinstance(t, Literal):
        lex = str(t).translate(_ESCAPES)
        if t.language:
            return f'"{lex}"@{t.language}'
        if t.datatype is not None:
            return f'"{lex}"^^<{t.datatype}>'
        return f'"{lex}"'
    raise TypeError(f"not an RDF term: {t!r}")


def ntriples(triples: Iterable[Triple]) -> str:
    """N-Triples text of the triples, one per line."""
    return "".join(f"{nt_term(s)} {nt_term(p)} {nt_term(o)} .\n" for s, p, o in triples)


def rdf_node(value: Any) -> Node:
    """The rdflib term of a tagged JSON value, exactly as Prolog stores it (no conversion)."""
    tag = value["t"]
    if tag == "iri":
        return URIRef(value["v"])
    if tag == "bnode":
        return BNode(value["v"])
    if tag == "lit":  # as written: rdflib would rewrite "1.0"^^xsd:decimal as "1" (normalize=False keeps it)
        return Literal(value["v"], lang=value.get("lang"), datatype=value.get("dt"), normalize=False)
    if tag == "atom":
        return URIRef(value["v"])
    raise ValueError(f"not an RDF term: {value!r}")


def python_value(value: Any) -> Any:
    """The Python value of a tagged JSON answer: URIRef, BNode, float/int/bool for numeric and boolean
    literals, Literal for other literals, str, list, Term, or None for an unbound variable."""
    if value is None or isinstance(value, (int, float)):
        return value
    if isinstance(value, list):
        return [python_value(v) for v in value]
    tag = value["t"]
    if tag == "iri":
        return URIRef(value["v"])
    if tag == "bnode":
        return BNode(value["v"])
    if tag in ("atom", "str", "text"):
        return value["v"]
    if tag == "float":
        return float(value["v"].replace("inf", "inf").replace("1.0Inf", "inf").replace("1.5NaN", "nan"))
    if tag == "lit":
        dt = value.get("dt")
        lex = value["v"]
        if dt in _NUMERIC and isinstance(lex, (int, float)):
            return lex
        lit = Literal(str(lex), lang=value.get("lang"), datatype=dt, normalize=False)
        if dt in _NUMERIC or dt == str(XSD.boolean):
            py = lit.toPython()
            if isinstance(py, (int, float, bool)):
                return py
            if hasattr(py, "__float__"):
                return float(py)
        return lit
    if tag == "term":
        return Term(value["f"], tuple(python_value(a) for a in value["a"]))
    raise ValueError(f"unknown answer tag {tag!r}")
