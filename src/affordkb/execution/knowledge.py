"""What the executive needs of the knowledge base: the scene's triples, one write transaction, and the
answers of a named rule (:class:`SceneKB`); :class:`StoreKB` is that over a store, its scene writer and the
Prolog engine."""

from __future__ import annotations

from typing import Protocol

from affordkb.kb.engine import PrologEngine
from affordkb.kb.goals import goal
from affordkb.kb.terms import Triple
from affordkb.perception.scene_graph import SceneWriter


class SceneKB(Protocol):
    """One scene's graph in the knowledge base, as the execution monitor uses it."""

    def triples(self) -> set[Triple]:
        """What the scene's graph holds now."""
        ...

    def commit(self, adds: list[Triple], removes: list[Triple], source: str = "") -> None:
        """Remove and add triples in one validated transaction (all or nothing)."""
        ...

    def ask(self, rule: str, *args: object, limit: int | None = None) -> list[dict]:
        """The answers (one dict of bindings each) of ``rule(args...)`` on the scene; ``args`` are Python values
        as :func:`affordkb.kb.goals.goal` takes them (a str is an atom, ``Var("T")`` a variable)."""
        ...


class StoreKB:
    """A scene's graph through its scene writer (kept in step with what is written) and the Prolog engine.

    Args:
        writer: The scene's :class:`~affordkb.perception.scene_graph.SceneWriter` (its store and scene).
        engine: The Prolog engine the store mirrors into.
    """

    def __init__(self, writer: SceneWriter, engine: PrologEngine) -> None:
        self.writer = writer
        self.engine = engine

    @property
    def scene(self) -> str:
        return self.writer.scene

    def triples(self) -> set[Triple]:
        store = self.writer.store
        return store.triples(self.scene) if store.has_scene(self.scene) else set()

    def commit(self, adds: list[Triple], removes: list[Triple], source: str = "") -> None:
        self.writer.commit(adds, removes, source=source)

    def ask(self, rule: str, *args: object, limit: int | None = None) -> list[dict]:
        text = goal(rule, *args)
        if limit is None:
            return self.engine.query(text, scene=self.scene).rows
        return self.engine.query(text, scene=self.scene, limit=limit).rows
