"""The RDF store: one named graph per scene, written only through validated transactions.

A commit is all or nothing: the change is checked against the shapes first, then sent to the Prolog
mirror, then applied to rdflib. If any step refuses, the store and the mirror stay as they were.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from rdflib import Dataset, Graph, Literal, URIRef
from rdflib.exceptions import ParserError
from rdflib.namespace import XSD
from rdflib.plugins.parsers.notation3 import BadSyntax

from affordkb import paths
from affordkb.kb.engine import PrologEngine
from affordkb.kb.errors import KBError, LoadError, ValidationError
from affordkb.kb.mirror import Mirror
from affordkb.kb.namespace import PREFIXES, SCENE_BASE, scene_graph_iri, scene_id
from affordkb.kb.terms import Triple
from affordkb.kb.validation import DataView, Validator

FORMATS = {  # file suffix -> rdflib format name
    ".ttl": "turtle", ".turtle": "turtle", ".nt": "nt", ".ntriples": "nt",
    ".jsonld": "json-ld", ".json": "json-ld",
}
EXPORT_FORMATS = {
    "turtle": "turtle", "ttl": "turtle", "nt": "nt", "ntriples": "nt", "json-ld": "json-ld", "jsonld": "json-ld",
}


@dataclass
class CommitReport:
    scene: str
    added: int
    removed: int
    size: int


def knowledge_graph() -> Graph:
    """The ontology and kb/ knowledge in one rdflib graph (what validation reasons with)."""
    g = Graph()
    for f in paths.kb_files():
        g.parse(f, format="turtle")
    return g


class Transaction:
    """Collects additions and removals to one scene; Store.transaction() commits them on exit."""

    def __init__(self, scene: str) -> None:
        self.scene = scene
        self.added: list[Triple] = []
        self.removed: list[Triple] = []
        self.clear_first = False

    def add(self, triple: Triple) -> None:
        self.added.append(triple)

    def add_all(self, triples: Iterable[Triple]) -> None:
        self.added.extend(triples)

    def remove(self, triple: Triple) -> None:
        self.removed.append(triple)

    def remove_all(self, triples: Iterable[Triple]) -> None:
        self.removed.extend(triples)

    def clear(self) -> None:
        """Replace the scene: everything it held goes, then the additions come."""
        self.clear_first = True


class Store:
    """Scene graphs in rdflib (in memory, or on disk with Oxigraph), mirrored into Prolog.

    Args:
        directory: keep scenes on disk here (Oxigraph); they survive restarts. None keeps them in memory.
        engine: the Prolog engine to mirror into; None keeps the store alone (no rules).
        validate: check writes against ontology/shapes.ttl (on by default; off only for benchmarks).
    """

    def __init__(self, directory: str | Path | None = None, engine: PrologEngine | None = None,
                 validate: bool = True) -> None:
        self._lock = threading.RLock()
        self.directory = Path(directory) if directory else None
        if self.directory is not None:
            self.directory.mkdir(parents=True, exist_ok=True)
            self.dataset = Dataset(store="Oxigraph")
            self.dataset.open(str(self.directory))
        else:
            self.dataset = Dataset()
        for prefix, base in PREFIXES.items():
            self.dataset.bind(prefix, base)
        self.kb = knowledge_graph()
        self.validator = Validator(Graph().parse(paths.shapes_file(), format="turtle"), self.kb) if validate else None
        self.mirror = Mirror(engine) if engine is not None else None
        if self.mirror is not None:
            for scene in self.scenes():  # an on-disk store brings its scenes back into Prolog
                self.mirror.replace(str(scene_graph_iri(scene)), self._graph(scene))

    # ------------------------------------------------------------------ reading
    def scenes(self) -> list[str]:
        """Ids of the scenes that hold triples or were created."""
        with self._lock:
            return sorted(scene_id(str(g.identifier)) for g in self.dataset.graphs()
                          if str(g.identifier).startswith(SCENE_BASE))

    def has_scene(self, scene: str) -> bool:
        return scene_id(str(scene_graph_iri(scene))) in self.scenes()

    def _graph(self, scene: str) -> Graph:
        # A view on the scene's graph that does not create it (Dataset.graph() would, even for a read).
        return Graph(store=self.dataset.store, identifier=scene_graph_iri(scene))

    def triples(self, scene: str) -> set[Triple]:
        with self._lock:
            return set(self._graph(scene))

    def size(self, scene: str) -> int:
        with self._lock:
            return len(self._graph(scene))

    # ------------------------------------------------------------------ writing
    @contextmanager
    def transaction(self, scene: str, source: str = "") -> Iterator[Transaction]:
        """Collect a change and commit it when the block ends (nothing is committed if it raises)."""
        tx = Transaction(scene)
        yield tx
        self.commit(tx, source=source)

    def commit(self, tx: Transaction, source: str = "") -> CommitReport:
        """Validate, mirror and apply a transaction, all or nothing.

        Raises:
            ValidationError: the change breaks a shape or uses unknown vocabulary.
            KBError: the mirror refused the change.
        """
        graph_iri = scene_graph_iri(tx.scene)
        tx.added = [canonical(t) for t in tx.added]
        tx.removed = [canonical(t) for t in tx.removed]
        with self._lock:
            graph = self._graph(tx.scene)
            wanted = dict.fromkeys(tx.added)  # ordered, without repeats
            if tx.clear_first:
                base, added, removed = None, list(wanted), set(graph)
            else:
                base = graph
                added = [t for t in wanted if t not in graph]
                removed = {t for t in tx.removed if t in graph and t not in wanted}
            if self.validator is not None:
                view = DataView(base, self.kb, added, () if base is None else removed)
                violations = self.validator.check(view, added, () if base is None else removed)
                if violations:
                    raise ValidationError(violations, source=source or tx.scene)
            if self.mirror is not None:
                if tx.clear_first:
                    self.mirror.replace(str(graph_iri), added)
                elif added or removed:
                    self.mirror.apply(str(graph_iri), added, removed)
            try:
                for t in removed:
                    graph.remove(t)
                self.dataset.addN((s, p, o, graph) for s, p, o in added)
                self.dataset.graph(graph_iri)  # the scene exists from its first commit, even when empty
            except Exception as e:  # undo in rdflib, then bring Prolog back to what rdflib holds
                for t in added:
                    graph.remove(t)
                self.dataset.addN((s, p, o, graph) for s, p, o in removed)
                if self.mirror is not None:
                    self.mirror.replace(str(graph_iri), graph)
                raise KBError(f"the store could not apply the change to scene {tx.scene!r}: {e}") from e
            return CommitReport(tx.scene, len(added), len(removed), len(graph))

    def add(self, scene: str, triples: Iterable[Triple], source: str = "") -> CommitReport:
        tx = Transaction(scene)
        tx.add_all(triples)
        return self.commit(tx, source)

    def remove(self, scene: str, triples: Iterable[Triple], source: str = "") -> CommitReport:
        tx = Transaction(scene)
        tx.remove_all(triples)
        return self.commit(tx, source)

    def replace(self, scene: str, triples: Iterable[Triple], source: str = "") -> CommitReport:
        tx = Transaction(scene)
        tx.clear()
        tx.add_all(triples)
        return self.commit(tx, source)

    def create(self, scene: str) -> None:
        """Make an empty scene."""
        with self._lock:
            self.dataset.graph(scene_graph_iri(scene))

    def drop(self, scene: str) -> None:
        """Delete a scene from the store and the mirror."""
        iri = scene_graph_iri(scene)
        with self._lock:
            if self.mirror is not None:
                self.mirror.drop(str(iri))
            self.dataset.remove_graph(self.dataset.graph(iri))

    # ------------------------------------------------------------------ files
    def load(self, scene: str, path: str | Path | None = None, data: str | None = None,
             format: str | None = None, replace: bool = False) -> CommitReport:
        """Parse a file (or text) and add its triples to the scene, validated as one transaction.

        Raises:
            LoadError: the file is missing or malformed (the message names file and line).
            ValidationError: its triples break a shape.
        """
        source = str(path) if path is not None else "<data>"
        triples = parse_rdf(path=path, data=data, format=format)
        return self.replace(scene, triples, source) if replace else self.add(scene, triples, source)

    def export(self, scene: str, format: str = "turtle") -> str:
        fmt = EXPORT_FORMATS.get(format.lower())
        if fmt is None:
            raise KBError(f"unknown export format {format!r}: use one of {', '.join(sorted(EXPORT_FORMATS))}")
        with self._lock:
            g = Graph()
            for prefix, base in PREFIXES.items():
                g.bind(prefix, base)
            for t in self._graph(scene):
                g.add(t)
        if fmt == "json-ld":
            return g.serialize(format="json-ld", context={k: v for k, v in PREFIXES.items()}, indent=2)
        return g.serialize(format=fmt)

    def close(self) -> None:
        with self._lock:
            self.dataset.close()


def canonical(t: Triple) -> Triple:
    """RDF 1.1 makes "x" and "x"^^xsd:string one term; rdflib keeps two, Prolog one: keep the plain one."""
    s, p, o = t
    if isinstance(o, Literal) and o.datatype == XSD.string:
        return s, p, Literal(str(o))
    return t


def parse_rdf(path: str | Path | None = None, data: str | None = None, format: str | None = None) -> list[Triple]:
    """Triples of an RDF file or text (Turtle, N-Triples, JSON-LD), or a LoadError naming file and line."""
    source = str(path) if path is not None else "<data>"
    if format is None:
        if path is None:
            raise LoadError("give the format of RDF text: turtle, nt or json-ld")
        format = FORMATS.get(Path(path).suffix.lower())
        if format is None:
            raise LoadError(f"{source}: unknown file type {Path(path).suffix!r}; use .ttl, .nt or .jsonld")
    format = EXPORT_FORMATS.get(format, format)
    if path is not None and not Path(path).is_file():
        raise LoadError(f"{source}: no such file")
    g = Graph()
    try:
        if path is not None:
            g.parse(str(path), format=format)
        else:
            g.parse(data=data, format=format)
    except BadSyntax as e:
        why = getattr(e, "_why", None) or e.message
        raise LoadError(f"{source}:{e.lines + 1}: Turtle syntax error: {why}") from None
    except json.JSONDecodeError as e:
        raise LoadError(f"{source}:{e.lineno}: JSON syntax error: {e.msg}") from None
    except (ParserError, ValueError, SyntaxError) as e:
        raise LoadError(f"{source}: {_locate(e, path, data)}{e}") from None
    return list(g)


def _locate(e: Exception, path: str | Path | None, data: str | None) -> str:
    """N-Triples errors quote the bad line; find its number."""
    text = str(e)
    if "Invalid line" in text or "Invalid" in text:
        body = Path(path).read_text(errors="replace") if path is not None else (data or "")
        for i, line in enumerate(body.splitlines(), 1):
            if line.strip() and line.strip()[:30] in text:
                return f"line {i}: "
    return ""


__all__ = ["CommitReport", "Store", "Transaction", "URIRef", "knowledge_graph", "parse_rdf"]
