"""The Prolog mirror: every committed change of a scene graph reaches SWI-Prolog's rdf_db as a diff."""

from __future__ import annotations

from collections.abc import Iterable

from affordkb.kb.engine import PrologEngine
from affordkb.kb.errors import KBError
from affordkb.kb.terms import Triple, ntriples, rdf_node


class Mirror:
    """Sends diffs of named graphs to the engine's rdf_db, in the graph of the same name."""

    def __init__(self, engine: PrologEngine) -> None:
        self.engine = engine

    def apply(self, graph: str, added: Iterable[Triple], removed: Iterable[Triple]) -> None:
        """Remove then add, in one rdf_db transaction."""
        self._check(self.engine.call_json("py_apply", str(graph), ntriples(added), ntriples(removed)))

    def replace(self, graph: str, triples: Iterable[Triple]) -> None:
        """The bulk path: the graph holds exactly these triples afterwards."""
        self._check(self.engine.call_json("py_replace", str(graph), ntriples(triples)))

    def drop(self, graph: str) -> None:
        self.replace(graph, ())

    def triples(self, graph: str) -> set[Triple]:
        """The graph's triples as Prolog holds them, as rdflib terms (for checking the round trip)."""
        reply = self._check(self.engine.call_json("py_graph_triples", str(graph)))
        return {tuple(rdf_node(t) for t in row) for row in reply["triples"]}  # type: ignore[misc]

    def graphs(self) -> dict[str, int]:
        reply = self._check(self.engine.call_json("py_graphs"))
        return {g["graph"]: g["triples"] for g in reply["graphs"]}

    @staticmethod
    def _check(reply: dict) -> dict:
        if not reply.get("ok"):
            err = reply.get("error", {})
            raise KBError(f"the Prolog mirror refused the change: {err.get('message', reply)}")
        return reply
