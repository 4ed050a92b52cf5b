"""The method's constants, read from kb/params.ttl (the same values the rules read with param/2)."""

from __future__ import annotations

from functools import lru_cache

from rdflib import RDF, Graph

from affordkb import paths
from affordkb.kb.namespace import AKB


@lru_cache(maxsize=1)
def params() -> dict[str, float]:
    """Every parameter by symbol: {"tau_coll": 0.8, "lambda_d": 20.0, ...}."""
    g = Graph().parse(paths.root() / "kb" / "params.ttl", format="turtle")
    out = {}
    for p in g.subjects(RDF.type, AKB.Parameter):
        out[str(g.value(p, AKB.symbol))] = float(g.value(p, AKB.defaultValue).toPython())
    return out


def param(symbol: str) -> float:
    """One parameter's value; a KeyError names the known symbols."""
    table = params()
    if symbol not in table:
        raise KeyError(f"no parameter {symbol!r} in kb/params.ttl; known: {', '.join(sorted(table))}")
    return table[symbol]
