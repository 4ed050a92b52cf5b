"""The RDF store: one named graph per scene, written only through validated transactions.

A commit is all or nothing: the change is checked against the shapes first, then sent to the Prolog
mirror, then applied to rdflib. If any step refuses, the store and the mirror stay as they were.
On disk, each commit (and each creation and drop of a scene) is one SPARQL update on the Oxigraph
store, which Oxigraph writes as one RocksDB write batch: a crash (kill -9) leaves it whole or absent.
"""

from __future__ import annotations

import re
import threading
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import pyoxigraph
from oxrdflib import OxigraphStore
from rdflib import BNode, Dataset, Graph, Literal, URIRef
from rdflib.graph import _assertnode
from rdflib.namespace import XSD
from rdflib.plugin import register
from rdflib.plugins.serializers.turtle import TurtleSerializer
from rdflib.serializer import Serializer

from affordkb import paths
from affordkb.kb.engine import PrologEngine
from affordkb.kb.errors import KBError, SceneExists, SceneMissing, ValidationError
from affordkb.kb.mirror import Mirror
from affordkb.kb.namespace import PREFIXES, SCENE_BASE, scene_graph_iri, scene_id
from affordkb.kb.rdf_input import parse_rdf
from affordkb.kb.terms import Triple, nt_term
from affordkb.kb.validation import DataView, Validator

EXACT_TURTLE = "affordkb-exact-turtle"
EXPORT_FORMATS = {
    "turtle": EXACT_TURTLE, "ttl": EXACT_TURTLE, "nt": "nt", "ntriples": "nt", "json-ld": "json-ld",
    "jsonld": "json-ld",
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
        # True: the scene must exist already (SceneMissing otherwise); False: it must not (SceneExists); None: either,
        # and a commit to a missing scene makes it. Checked with the commit, where another process's write to a
        # shared store cannot slip in between.
        self.must_exist: bool | None = None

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
        # On disk we hold the pyoxigraph store ourselves: rdflib reads through oxrdflib, commits go straight to
        # Oxigraph as one update each (oxrdflib writes triple by triple, each its own transaction).
        self._oxigraph: pyoxigraph.Store | None = self._open_oxigraph()
        if self._oxigraph is not None:
            self.dataset = Dataset(store=_OxigraphReader(store=self._oxigraph))
        else:
            self.dataset = Dataset()
        for prefix, base in PREFIXES.items():
            self.dataset.bind(prefix, base)
        self.kb = knowledge_graph()
        self.validator = Validator(Graph().parse(paths.shapes_file(), format="turtle"), self.kb) if validate else None
        self.mirror = Mirror(engine) if engine is not None else None
        if self.mirror is not None:
            self._restore_mirror()

    def _open_oxigraph(self) -> pyoxigraph.Store | None:
        """The Oxigraph store commits go to: on disk in `directory`; None keeps scenes in rdflib's memory."""
        if self.directory is None:
            return None
        self.directory.mkdir(parents=True, exist_ok=True)
        return pyoxigraph.Store(str(self.directory))

    def _restore_mirror(self) -> None:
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
            SceneExists, SceneMissing: the scene is there, or is not, against `tx.must_exist`.
            KBError: the mirror refused the change.
        """
        graph_iri = scene_graph_iri(tx.scene)
        self._canonicalise(tx)
        with self._lock:
            if tx.must_exist is not None:
                check_presence(tx, self.has_scene(tx.scene))
            graph = self._graph(tx.scene)
            added, removed = self._checked_change(tx, graph, source)
            if self.mirror is not None:
                if tx.clear_first:
                    self.mirror.replace(str(graph_iri), added)
                elif added or removed:
                    self.mirror.apply(str(graph_iri), added, removed)
            try:
                self._apply(graph, added, removed, tx.clear_first)
            except Exception as e:  # the store holds what it held: bring Prolog back to it
                if self.mirror is not None:
                    self.mirror.replace(str(graph_iri), graph)
                raise KBError(f"the store could not apply the change to scene {tx.scene!r}: {e}") from e
            return CommitReport(tx.scene, len(added), len(removed), len(graph))

    def _canonicalise(self, tx: Transaction) -> None:
        tx.added = [canonical(t) for t in tx.added]
        tx.removed = [canonical(t) for t in tx.removed]
        if self._oxigraph is not None:  # what Oxigraph will hold, for the mirror and for removals as written
            tx.added, tx.removed = as_oxigraph_holds(tx.added), as_oxigraph_holds(tx.removed)

    def _checked_change(self, tx: Transaction, graph: Graph, source: str) -> tuple[list[Triple], set[Triple]]:
        """What the transaction adds to and removes from the scene's graph as it is, validated against it.

        Raises:
            ValidationError: the change breaks a shape or uses unknown vocabulary.
        """
        wanted = dict.fromkeys(tx.added)  # ordered, without repeats
        if tx.clear_first:
            base, added, removed, held = None, list(wanted), set(graph), None
        else:
            base = graph
            # What the graph holds at the subjects the change touches: one lookup per subject, not per triple.
            held = DataView(graph, self.kb)
            added = [t for t in wanted if t[2] not in held.base_triples(t[0]).get(t[1], ())]
            removed = {t for t in tx.removed if t[2] in held.base_triples(t[0]).get(t[1], ()) and t not in wanted}
        if self.validator is not None:
            view = DataView(base, self.kb, added, () if base is None else removed, known=held)
            violations = self.validator.check(view, added, () if base is None else removed)
            if violations:
                raise ValidationError(violations, source=source or tx.scene)
        return added, removed

    def _apply(self, graph: Graph, added: list[Triple], removed: set[Triple], clear: bool) -> None:
        """Write a validated change; the scene exists from its first commit, even when it is empty."""
        if self._oxigraph is not None:
            self._oxigraph.update(sparql_update(graph.identifier, added, removed, clear),
                                  custom_functions=_bnode_functions())
            return
        try:  # in memory: triple by triple, undone by hand if one fails
            for t in removed:
                graph.remove(t)
            # Straight to the memory store with the graph in hand: Dataset.addN looks the graph up per triple.
            self.dataset.store.addN((s, p, o, graph) for s, p, o in added if _assertnode(s, p, o))
            self.dataset.graph(graph.identifier)
        except Exception:
            for t in added:
                graph.remove(t)
            self.dataset.addN((s, p, o, graph) for s, p, o in removed)
            raise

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
        """Make an empty scene (Oxigraph keeps an empty named graph: it survives a restart)."""
        with self._lock:
            self.dataset.graph(scene_graph_iri(scene))

    def drop(self, scene: str) -> None:
        """Delete a scene from the store and the mirror, both or neither."""
        iri = scene_graph_iri(scene)
        with self._lock:
            if self.mirror is not None:
                self.mirror.drop(str(iri))
            try:
                if self._oxigraph is not None:  # triples and graph name in one transaction
                    self._oxigraph.update(f"DROP SILENT GRAPH {nt_term(iri)}")
                else:
                    self.dataset.remove_graph(self._graph(scene))
            except Exception as e:
                if self.mirror is not None:
                    self.mirror.replace(str(iri), self._graph(scene))
                raise KBError(f"the store could not drop scene {scene!r}: {e}") from e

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
            self._oxigraph = None  # the last reference: RocksDB closes and the directory may be opened again


# Turtle's bare numbers and booleans, by datatype: a literal is written bare only when its lexical form is one.
_BARE = {XSD.integer: re.compile(r"[+-]?[0-9]+"), XSD.decimal: re.compile(r"[+-]?[0-9]*\.[0-9]+"),
         XSD.double: re.compile(r"[+-]?([0-9]+\.[0-9]*|\.[0-9]+|[0-9]+)[eE][+-]?[0-9]+"),
         XSD.boolean: re.compile(r"true|false")}


class _ExactTurtleSerializer(TurtleSerializer):
    """rdflib's Turtle writer, writing each literal as its lexical form. rdflib writes a number or boolean bare in
    its own spelling ("0.85"^^xsd:double as 8.5e-01, "1"^^xsd:decimal as 1.0) and takes the lexical form for a
    bare token even where it is none ("1."^^xsd:decimal as 1., which Turtle cannot read, "1"^^xsd:boolean as 1,
    an integer): those are written quoted with their datatype."""

    def label(self, node, position):  # noqa: ANN001, ANN201 - rdflib's signature
        if isinstance(node, Literal) and node.datatype in _BARE:
            lexical = str(node)
            if not (_BARE[node.datatype].fullmatch(lexical) and node._literal_n3(use_plain=True) == lexical):
                return node._literal_n3(use_plain=False, qname_callback=lambda dt: self.get_pname(dt, False))
        return super().label(node, position)


register(EXACT_TURTLE, Serializer, __name__, "_ExactTurtleSerializer")


class _OxigraphReader(OxigraphStore):
    """oxrdflib's store, reading a plain literal back plain: it gives every one xsd:string, which RDF 1.1 makes
    the same term but rdflib does not, so a scene read from disk would differ from what was committed (and
    from the mirror, which a restart would then fill with the typed twins)."""

    def triples(self, triple_pattern: tuple, context: Graph | None = None) -> Iterator[tuple[Triple, Iterator]]:
        for t, contexts in super().triples(triple_pattern, context):
            yield canonical(t), contexts


_BNODE = "urn:affordkb:sparql:bnode"  # our SPARQL function: the blank node with this label


def _bnode_functions() -> dict:
    # SPARQL gives a blank node written in an update a fresh label, and DELETE DATA refuses them; the scene's
    # own labels reach Oxigraph through this function instead (what the mirror and later commits name them by).
    return {pyoxigraph.NamedNode(_BNODE): lambda label: pyoxigraph.BlankNode(label.value)}


def sparql_update(graph: URIRef, added: Iterable[Triple], removed: Iterable[Triple], clear: bool = False) -> str:
    """One SPARQL update that makes the change to the named graph (Oxigraph runs an update as one transaction).

    Ground triples go in DELETE DATA / INSERT DATA; triples with blank nodes in one DELETE/INSERT whose WHERE
    binds each blank node by its label (through _BNODE), so no other blank node is touched.
    """
    g = nt_term(graph)
    ops = [f"CREATE SILENT GRAPH {g}"]  # the scene's marker, in the same transaction as its triples
    if clear:
        ops.append(f"CLEAR SILENT GRAPH {g}")
    ground_removed, blank_removed = _split_blank(removed)
    ground_added, blank_added = _split_blank(added)
    if ground_removed:
        ops.append(f"DELETE DATA {{ GRAPH {g} {{\n{_lines(ground_removed, {})}}} }}")
    if blank_removed or blank_added:
        names: dict[BNode, str] = {}
        for t in blank_removed + blank_added:
            for term in t:
                if isinstance(term, BNode) and term not in names:
                    # A label Oxigraph refuses raises here: inside the update it would only leave ?b unbound
                    # and skip the triple, while the mirror holds it.
                    pyoxigraph.BlankNode(str(term))
                    names[term] = f"?b{len(names)}"
        clauses = [f"{verb} {{ GRAPH {g} {{\n{_lines(ts, names)}}} }}"
                   for verb, ts in (("DELETE", blank_removed), ("INSERT", blank_added)) if ts]
        binds = " ".join(f'BIND(<{_BNODE}>({nt_term(Literal(str(b)))}) AS {v})' for b, v in names.items())
        ops.append(f"{' '.join(clauses)} WHERE {{ {binds} }}")
    if ground_added:
        ops.append(f"INSERT DATA {{ GRAPH {g} {{\n{_lines(ground_added, {})}}} }}")
    return " ;\n".join(ops)


def _split_blank(triples: Iterable[Triple]) -> tuple[list[Triple], list[Triple]]:
    ground: list[Triple] = []
    blank: list[Triple] = []
    for t in triples:
        (blank if any(isinstance(term, BNode) for term in t) else ground).append(t)
    return ground, blank


def _lines(triples: list[Triple], names: dict[BNode, str]) -> str:
    # N-Triples escapes are SPARQL's too (ECHAR, UCHAR), so literals arrive with their exact lexical form.
    return "".join(" ".join(names[x] if isinstance(x, BNode) else nt_term(x) for x in t) + " .\n" for t in triples)


_HELD: dict[tuple[str, str], Literal] = {}  # (lexical form, datatype) -> the literal Oxigraph holds for it


def as_oxigraph_holds(triples: list[Triple]) -> list[Triple]:
    """The triples with each typed literal as the on-disk store reads it back. Oxigraph keeps numbers, booleans and
    dates by value ("0.85e0"^^xsd:double as "0.85", "1."^^xsd:decimal as "1", "3"^^xsd:int as "3"^^xsd:integer),
    and oxrdflib makes its literal into rdflib's canonical one ("1"^^xsd:double as "1.0"). The mirror must hold
    that form too, and a removal written as the addition was must find it."""
    typed = {(str(o), str(o.datatype)) for _, _, o in triples
             if isinstance(o, Literal) and o.datatype is not None and o.datatype != XSD.string}
    new = sorted(typed - _HELD.keys())
    if new:
        if len(_HELD) > 100_000:
            _HELD.clear()
        scratch = pyoxigraph.Store()  # in memory: Oxigraph's own encoding, read back
        p = pyoxigraph.NamedNode("urn:affordkb:held")
        scratch.extend(pyoxigraph.Quad(pyoxigraph.NamedNode(f"urn:affordkb:held:{i}"), p,
                                       pyoxigraph.Literal(lex, datatype=pyoxigraph.NamedNode(dt)))
                       for i, (lex, dt) in enumerate(new))
        for q in scratch:
            o = q.object
            _HELD[new[int(q.subject.value.rsplit(":", 1)[1])]] = Literal(o.value, datatype=URIRef(o.datatype.value))
    if not typed:
        return triples
    return [(s, p, _HELD.get((str(o), str(o.datatype)), o)) if isinstance(o, Literal) and o.datatype is not None
            else (s, p, o) for s, p, o in triples]


def check_presence(tx: Transaction, present: bool) -> None:
    """Raise SceneExists or SceneMissing when the scene's presence is not what the transaction needs."""
    if tx.must_exist is True and not present:
        raise SceneMissing(tx.scene)
    if tx.must_exist is False and present:
        raise SceneExists(tx.scene)


def canonical(t: Triple) -> Triple:
    """RDF 1.1 makes "x" and "x"^^xsd:string one term; rdflib keeps two, Prolog one: keep the plain one."""
    s, p, o = t
    if isinstance(o, Literal) and o.datatype == XSD.string:
        return s, p, Literal(str(o))
    return t


__all__ = ["CommitReport", "Store", "Transaction", "URIRef", "knowledge_graph", "parse_rdf"]
