"""Scenes in a SPARQL server that several service processes share (`oxigraph serve`), each with its own mirror.

Each process keeps a copy of the scenes it was asked about: in an in-memory Oxigraph store read through rdflib (the
same reading as the on-disk Store, so the same literal forms) and in its Prolog mirror. The server holds, beside each
scene's named graph, the scene's version: a number and a token that every commit replaces, in a graph of its own.

- Reading: `refresh(scene)` asks the server for the version (one small query) and, when the copy is older, fetches
  the scene and replaces the copy and the mirror. The service calls it before every request on a scene, so a query
  that starts after a write was acknowledged, at any process, sees the write.
- Writing: under the scene's write lock (a flock that every process of this machine takes, see write_locks), the
  copy is brought up to date, the change validated against it (all or nothing, as in Store), sent to the mirror, and
  then sent to the server as one update (one transaction) whose every operation is conditional on the version the
  change was validated against, and which writes the next version. The version read back says whether the update
  landed: if a writer the lock does not cover (another machine) got in first, the change is validated again on the
  new scene, `commit_attempts` times at most, then WriteConflict.
- Blank nodes cross the wire as IRIs under SKOLEM_BASE and come back as the same blank nodes (a SPARQL update
  would give a blank node a fresh label, and a remote server cannot run the custom function the embedded store
  uses for that); client IRIs under it, or under the versions' namespace, are refused.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import quote, unquote

import pyoxigraph
from rdflib import BNode, Literal, URIRef

from affordkb.kb.engine import PrologEngine
from affordkb.kb.errors import KBError, ValidationError, Violation, WriteConflict
from affordkb.kb.namespace import SCENE_BASE, scene_graph_iri, scene_id
from affordkb.kb.sparql_http import SparqlClient
from affordkb.kb.store import CommitReport, Store, Transaction, check_presence
from affordkb.kb.terms import Triple, nt_term
from affordkb.kb.write_locks import FileLocks, KeyedLocks, default_lock_dir

SETTINGS_FILE = Path(__file__).with_name("remote_store.json")
STORE_NS = "https://w3id.org/affordkb/store#"
VERSIONS_GRAPH = URIRef(STORE_NS + "versions")
VERSION = URIRef(STORE_NS + "version")
TOKEN = URIRef(STORE_NS + "token")
SKOLEM_BASE = "https://w3id.org/affordkb/.well-known/genid/"  # RDF 1.1's place for skolem IRIs
RESERVED = (STORE_NS, SKOLEM_BASE)


@dataclass(frozen=True)
class RemoteSettings:
    """How the client talks to the server; see remote_store.json for the values in force."""

    timeout_s: float
    commit_attempts: int
    lock_stripes: int
    retry_after_s: int

    @classmethod
    def load(cls, path: Path = SETTINGS_FILE) -> RemoteSettings:
        return cls(**{k: v for k, v in json.loads(path.read_text()).items() if not k.startswith("_")})


@dataclass(frozen=True)
class Version:
    """A scene's version in the shared store: the count of its commits and the last one's token (tokens, if
    writers outside one lock ever committed the same number at once: the next commit mends that)."""

    number: int
    tokens: tuple[str, ...]


class RemoteStore(Store):
    """Scenes in a SPARQL server shared by processes, mirrored into this process's Prolog engine.

    Args:
        url: the server, e.g. http://127.0.0.1:7878 (`oxigraph serve --location DIR --bind 127.0.0.1:7878`).
        engine: the Prolog engine to mirror into; None keeps the copy alone (no rules).
        validate: check writes against ontology/shapes.ttl.
        lock_dir: the folder of the write locks; every process writing to this server from this machine must
            use the same one (the default is derived from the URL).
        settings: timeouts, attempts and lock files (remote_store.json by default).
    """

    def __init__(self, url: str, engine: PrologEngine | None = None, validate: bool = True,
                 lock_dir: str | Path | None = None, settings: RemoteSettings | None = None) -> None:
        self.settings = settings or RemoteSettings.load()
        self.client = SparqlClient(url, self.settings.timeout_s, self.settings.retry_after_s)
        self.url = self.client.endpoint.url
        self.write_lock = FileLocks(lock_dir or default_lock_dir(self.url), self.settings.lock_stripes)
        self._scene_lock = KeyedLocks()  # a scene's copy: one refresh or commit at a time in this process
        self._held: dict[str, Version] = {}  # scene -> the version its copy (and mirror) holds
        self._copied: set[str] = set()  # scenes whose copy or mirror may hold triples
        super().__init__(directory=None, engine=engine, validate=validate)

    def _open_oxigraph(self) -> pyoxigraph.Store:
        return pyoxigraph.Store()  # the copy, in memory: Oxigraph's literal forms, as the server keeps them

    def _restore_mirror(self) -> None:
        pass  # scenes reach the copy and the mirror when first asked for (refresh)

    # ------------------------------------------------------------------ reading
    def scenes(self) -> list[str]:
        """Ids of the scenes the server holds (every process's)."""
        rows = self.client.select(f"SELECT DISTINCT ?g WHERE {{ GRAPH {nt_term(VERSIONS_GRAPH)} "
                                  f"{{ ?g {nt_term(VERSION)} ?v }} }}")
        return sorted(scene_id(r["g"]["value"]) for r in rows if r["g"]["value"].startswith(SCENE_BASE))

    def has_scene(self, scene: str) -> bool:
        return self.refresh(scene)

    def refresh(self, scene: str) -> bool:
        """Bring this process's copy and mirror of the scene up to the server's version; whether the scene exists."""
        with self._scene_lock(scene):
            return self._refresh(scene) is not None

    def triples(self, scene: str) -> set[Triple]:
        self.refresh(scene)
        return super().triples(scene)

    def size(self, scene: str) -> int:
        rows = self.client.select(f"SELECT (COUNT(*) AS ?n) WHERE {{ GRAPH {nt_term(scene_graph_iri(scene))} "
                                  "{ ?s ?p ?o } }")
        return int(rows[0]["n"]["value"]) if rows else 0

    def export(self, scene: str, format: str = "turtle") -> str:
        self.refresh(scene)
        return super().export(scene, format)

    def version(self, scene: str) -> Version | None:
        """The scene's version on the server; None when it holds no such scene."""
        g = nt_term(scene_graph_iri(scene))
        rows = self.client.select(f"SELECT ?v ?t WHERE {{ GRAPH {nt_term(VERSIONS_GRAPH)} "
                                  f"{{ {g} {nt_term(VERSION)} ?v . {g} {nt_term(TOKEN)} ?t }} }}")
        if not rows:
            return None
        return Version(max(int(r["v"]["value"]) for r in rows), tuple(sorted({r["t"]["value"] for r in rows})))

    def _refresh(self, scene: str) -> Version | None:
        """refresh() holding the scene's lock: the version the copy holds now (None: no such scene)."""
        remote = self.version(scene)  # read first: the triples fetched after it are at least as new
        if remote is not None and self._held.get(scene) == remote:
            return remote
        if remote is None and scene not in self._copied:
            return None  # nothing here to clear (a 404 costs the one query)
        iri = scene_graph_iri(scene)
        quads = [] if remote is None else self._fetch(iri)
        with self._lock:
            self._oxigraph.update(f"CLEAR SILENT GRAPH {nt_term(iri)}")
            self._oxigraph.extend(quads)
            self._held.pop(scene, None)
            self._copied.add(scene)
            if self.mirror is not None:
                self.mirror.replace(str(iri), self._graph(scene))
            if remote is None:
                self._copied.discard(scene)
            else:
                self._held[scene] = remote
        return remote

    def _fetch(self, iri: URIRef) -> list[pyoxigraph.Quad]:
        data = self.client.construct(f"CONSTRUCT {{ ?s ?p ?o }} WHERE {{ GRAPH {nt_term(iri)} {{ ?s ?p ?o }} }}")
        graph = pyoxigraph.NamedNode(str(iri))
        return [pyoxigraph.Quad(_unskolem(q.subject), q.predicate, _unskolem(q.object), graph)
                for q in pyoxigraph.parse(data, format=pyoxigraph.RdfFormat.N_TRIPLES)]

    # ------------------------------------------------------------------ writing
    def commit(self, tx: Transaction, source: str = "") -> CommitReport:
        """Validate, mirror and write a transaction to the shared store, all or nothing, serialised with every
        other write to the scene.

        Raises:
            ValidationError: the change breaks a shape, uses unknown vocabulary or the store's reserved IRIs.
            SceneExists, SceneMissing: the scene is there, or is not, against `tx.must_exist`.
            WriteConflict: other writers changed the scene first, `commit_attempts` times.
            StoreUnavailable: the server did not answer (the write may or may not have landed).
            KBError: the mirror or the server refused the change.
        """
        self._canonicalise(tx)
        _refuse_reserved(tx.added, source or tx.scene)
        iri = scene_graph_iri(tx.scene)
        with self._scene_lock(tx.scene), self.write_lock(tx.scene):
            for _ in range(self.settings.commit_attempts):
                held = self._refresh(tx.scene)
                if tx.must_exist is not None:
                    check_presence(tx, held is not None)
                with self._lock:
                    graph = self._graph(tx.scene)
                    added, removed = self._checked_change(tx, graph, source)
                if held is not None and not (added or removed):
                    return CommitReport(tx.scene, 0, 0, len(graph))  # nothing to write: no new version
                wire_added, wire_removed = _skolem_all(added), _skolem_all(removed)  # blank labels checked here
                new = Version((held.number if held else 0) + 1, (secrets.token_hex(16),))
                self._copied.add(tx.scene)
                if self.mirror is not None:
                    if tx.clear_first or held is None:
                        self.mirror.replace(str(iri), added)
                    else:
                        self.mirror.apply(str(iri), added, removed)
                try:
                    self.client.update(commit_update(iri, held, new, wire_added, wire_removed,
                                                     tx.clear_first or held is None))
                    landed = _landed(self.version(tx.scene), new)
                except BaseException:
                    self._forget(tx.scene, iri)  # landed or not: the next refresh fetches what the server holds
                    raise
                if landed:
                    with self._lock:
                        self._apply(graph, added, removed, tx.clear_first or held is None)
                        self._held[tx.scene] = new
                        return CommitReport(tx.scene, len(added), len(removed), len(graph))
                self._forget(tx.scene, iri)  # another writer's version: validate again on what it wrote
        raise WriteConflict(f"scene {tx.scene!r} changed under this write {self.settings.commit_attempts} times "
                            "(writers on other machines?); nothing was written, try again",
                            self.settings.retry_after_s)

    def _forget(self, scene: str, iri: URIRef) -> None:
        """The copy is not known to match the server: the mirror back to the copy, and fetched on next refresh."""
        self._held.pop(scene, None)
        if self.mirror is not None:
            with self._lock:
                self.mirror.replace(str(iri), self._graph(scene))

    def create(self, scene: str) -> None:
        """Make an empty scene unless the server holds one of that id."""
        self.commit(Transaction(scene))

    def drop(self, scene: str) -> None:
        """Delete a scene from the server, the copy and the mirror (serialised with the scene's writes)."""
        iri = scene_graph_iri(scene)
        with self._scene_lock(scene), self.write_lock(scene):
            for _ in range(self.settings.commit_attempts):
                held = self._refresh(scene)
                if held is None:
                    return
                if self.mirror is not None:
                    self.mirror.drop(str(iri))
                try:
                    self.client.update(drop_update(iri, held))
                    gone = self.version(scene) is None
                except BaseException:
                    self._forget(scene, iri)
                    raise
                if gone:
                    with self._lock:
                        self._oxigraph.update(f"CLEAR SILENT GRAPH {nt_term(iri)}")
                        self._held.pop(scene, None)
                        self._copied.discard(scene)
                    return
                self._forget(scene, iri)
        raise WriteConflict(f"scene {scene!r} changed under this delete {self.settings.commit_attempts} times; "
                            "it is still there, try again", self.settings.retry_after_s)

    def close(self) -> None:
        super().close()
        self.client.close()


# ---------------------------------------------------------------------- the wire
def commit_update(iri: URIRef, held: Version | None, new: Version, added: list[str], removed: list[str],
                  clear: bool) -> str:
    """One SPARQL update (one transaction in Oxigraph) that makes the change only if the scene is still at `held`
    (absent, for None) and moves it to `new`. `added` and `removed` are triples in N-Triples, blank nodes skolemised.
    """
    g, cond = nt_term(iri), _condition(iri, held)
    ops = []
    if clear:  # a new scene's graph is cleared too: triples no version names are no scene's
        ops.append(f"DELETE {{ GRAPH {g} {{ ?s ?p ?o }} }} WHERE {{ {cond} GRAPH {g} {{ ?s ?p ?o }} }}")
    if removed:
        ops.append(f"DELETE {{ GRAPH {g} {{\n{''.join(removed)}}} }} WHERE {{ {cond} }}")
    if added:
        ops.append(f"INSERT {{ GRAPH {g} {{\n{''.join(added)}}} }} WHERE {{ {cond} }}")
    # Last: every operation before it tests the version this one replaces.
    vg = nt_term(VERSIONS_GRAPH)
    stamp = (f"{g} {nt_term(VERSION)} {new.number} . "
             + " ".join(f"{g} {nt_term(TOKEN)} {nt_term(Literal(t))} ." for t in new.tokens))
    if held is None:
        ops.append(f"INSERT {{ GRAPH {vg} {{ {stamp} }} }} WHERE {{ {cond} }}")
    else:
        ops.append(f"DELETE {{ GRAPH {vg} {{ {g} ?mp ?mo }} }} INSERT {{ GRAPH {vg} {{ {stamp} }} }} "
                   f"WHERE {{ {cond} GRAPH {vg} {{ {g} ?mp ?mo }} }}")
    return " ;\n".join(ops)


def _landed(now: Version | None, new: Version) -> bool:
    # Our token at our number: landed (beside another writer's, if one outside the lock committed at the same
    # moment: a fork that the next commit mends). Anything else: it did not.
    return now is not None and now.number == new.number and new.tokens[0] in now.tokens


def drop_update(iri: URIRef, held: Version) -> str:
    """One SPARQL update that deletes the scene's triples and version, only if it is still at `held`."""
    g, cond, vg = nt_term(iri), _condition(iri, held), nt_term(VERSIONS_GRAPH)
    return (f"DELETE {{ GRAPH {g} {{ ?s ?p ?o }} }} WHERE {{ {cond} GRAPH {g} {{ ?s ?p ?o }} }} ;\n"
            f"DELETE {{ GRAPH {vg} {{ {g} ?mp ?mo }} }} WHERE {{ {cond} GRAPH {vg} {{ {g} ?mp ?mo }} }}")


def _condition(iri: URIRef, held: Version | None) -> str:
    g, vg = nt_term(iri), nt_term(VERSIONS_GRAPH)
    if held is None:
        return f"FILTER NOT EXISTS {{ GRAPH {vg} {{ {g} {nt_term(VERSION)} ?any }} }}"
    tokens = " ".join(f"{g} {nt_term(TOKEN)} {nt_term(Literal(t))} ." for t in held.tokens)
    return f"GRAPH {vg} {{ {g} {nt_term(VERSION)} {held.number} . {tokens} }}"


def skolem(term):  # noqa: ANN001, ANN201 - an rdflib term in, the term on the wire out
    """A blank node as the IRI it crosses the wire as (its label percent-encoded); other terms as they are.

    Raises:
        KBError: a label Oxigraph refuses (the copy could not hold it).
    """
    if not isinstance(term, BNode):
        return term
    try:
        pyoxigraph.BlankNode(str(term))
    except ValueError as e:
        raise KBError(f"blank node label {str(term)!r} is not one Oxigraph accepts: {e}") from None
    return URIRef(SKOLEM_BASE + quote(str(term), safe=""))


def _skolem_all(triples: Iterable[Triple]) -> list[str]:
    return [f"{nt_term(skolem(s))} {nt_term(p)} {nt_term(skolem(o))} .\n" for s, p, o in triples]


def _unskolem(term):  # noqa: ANN001, ANN202 - a pyoxigraph term
    if isinstance(term, pyoxigraph.NamedNode) and term.value.startswith(SKOLEM_BASE):
        return pyoxigraph.BlankNode(unquote(term.value[len(SKOLEM_BASE):]))
    return term


def _refuse_reserved(triples: Iterable[Triple], source: str) -> None:
    bad = [Violation(focus=str(term), path=None, value=None,
                     message=f"IRIs under {next(r for r in RESERVED if str(term).startswith(r))} are the shared "
                             "store's own (versions and blank nodes on the wire); use another IRI")
           for t in triples for term in t if isinstance(term, URIRef) and str(term).startswith(RESERVED)]
    if bad:
        raise ValidationError(bad[:100], source=source)


__all__ = ["RemoteSettings", "RemoteStore", "Version", "commit_update", "drop_update", "skolem"]
