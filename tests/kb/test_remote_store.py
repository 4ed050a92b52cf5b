"""The shared store (kb.remote_store) against a real `oxigraph serve`: exact round trips between processes' copies and
mirrors, versions, conditional updates, reserved IRIs, and all-or-nothing writes.

Each RemoteStore here stands for one service process: one writes, another (with no engine, or a fresh one) reads.
"Exact" is what the on-disk Store keeps: Oxigraph holds numbers by value ("0.850"^^xsd:double as "0.85"), so the
shared store's copies and mirrors must hold what an on-disk Store holds for the same file, no more and no less.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest
from exact_terms import MUG, RDFS_LABEL, tricky
from rdflib import RDF, BNode, Literal, URIRef
from rdflib.namespace import XSD

from affordkb.kb.errors import KBError, SceneExists, SceneMissing, ValidationError
from affordkb.kb.mirror import Mirror
from affordkb.kb.namespace import AKB, scene_graph_iri
from affordkb.kb.rdf_input import parse_rdf
from affordkb.kb.remote_store import SKOLEM_BASE, RemoteStore, Version, commit_update, skolem
from affordkb.kb.sparql_http import Endpoint
from affordkb.kb.store import Store, Transaction


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


# The oxigraph server helper lives with the API tests, which start it beside `affordkb serve`.
_API = Path(__file__).resolve().parents[1] / "api"
sys.path.insert(0, str(_API))
OxigraphServer = _load("store_server", _API / "store_server.py").OxigraphServer

LEXICAL = (Path(__file__).with_name("test_mirror_lexical.py")).read_text().split('TURTLE = """', 1)[1].split('"""')[0]


@pytest.fixture(scope="module")
def oxigraph(tmp_path_factory):
    server = OxigraphServer(tmp_path_factory.mktemp("shared") / "store").start()
    yield server
    server.stop()


@pytest.fixture
def locks(tmp_path):
    return tmp_path / "locks"


def test_a_write_in_one_copy_reaches_another_and_a_fresh_mirror_exactly(oxigraph, locks, engine, scene_id):
    """IRIs, blank-node labels, language tags, datatypes and escapes cross the wire (blank nodes as skolem IRIs)
    and come back the same in another process's copy, and in a mirror filled from the server."""
    a, b = BNode("edge7"), BNode()
    triples = tricky(a, b)
    writer = RemoteStore(oxigraph.url, engine=engine, lock_dir=locks)
    reader = RemoteStore(oxigraph.url, lock_dir=locks)
    writer.add(scene_id, triples)
    with writer.transaction(scene_id) as tx:  # one edge's score changes; the other blank node keeps its own
        tx.remove((a, AKB.riskScore, Literal("0.85", datatype=XSD.double)))
        tx.add((a, AKB.riskScore, Literal("0.25", datatype=XSD.double)))
    expected = (set(triples) - {(a, AKB.riskScore, Literal("0.85", datatype=XSD.double))}) | {
        (a, AKB.riskScore, Literal("0.25", datatype=XSD.double))}
    graph = str(scene_graph_iri(scene_id))
    assert writer.triples(scene_id) == expected
    assert writer.mirror.triples(graph) == expected
    assert reader.triples(scene_id) == expected
    assert reader.version(scene_id) == writer.version(scene_id) and writer.version(scene_id).number == 2
    writer.close()
    Mirror(engine).drop(graph)  # a process that never saw the scene: its mirror comes from the server
    fresh = RemoteStore(oxigraph.url, engine=engine, lock_dir=locks)
    assert fresh.refresh(scene_id)
    assert fresh.mirror.triples(graph) == expected == fresh.triples(scene_id)
    fresh.close()
    reader.close()


def test_literal_forms_are_the_on_disk_stores(oxigraph, locks, engine, scene_id, tmp_path):
    """The lexical corpus of test_mirror_lexical: what the shared store's copies and mirrors hold is exactly what
    an on-disk Store holds for it (Oxigraph's forms), in the writer, in a reader, and in a mirror fetched anew."""
    disk = Store(directory=tmp_path / "disk", validate=False)
    disk.load(scene_id, data=LEXICAL, format="turtle")
    want = disk.triples(scene_id)
    disk.close()
    writer = RemoteStore(oxigraph.url, engine=engine, lock_dir=locks, validate=False)
    writer.load(scene_id, data=LEXICAL, format="turtle")
    graph = str(scene_graph_iri(scene_id))
    assert writer.triples(scene_id) == want == writer.mirror.triples(graph)
    assert RemoteStore(oxigraph.url, lock_dir=locks, validate=False).triples(scene_id) == want
    writer.close()
    Mirror(engine).drop(graph)
    fresh = RemoteStore(oxigraph.url, engine=engine, lock_dir=locks, validate=False)
    assert fresh.triples(scene_id) == want == fresh.mirror.triples(graph)
    # each removal, written as the file writes the literal, reaches exactly its own term, everywhere
    left = set(want)
    for t in sorted(parse_rdf(data=LEXICAL, format="turtle"))[:12]:
        fresh.remove(scene_id, [t])
        held = fresh.triples(scene_id)
        assert fresh.mirror.triples(graph) == held
        left = held
    assert RemoteStore(oxigraph.url, lock_dir=locks, validate=False).triples(scene_id) == left
    fresh.close()


def test_a_refused_write_leaves_the_server_the_copy_and_the_mirror_as_they_were(oxigraph, locks, engine, scene_id):
    store = RemoteStore(oxigraph.url, engine=engine, lock_dir=locks)
    store.add(scene_id, MUG)
    before = store.version(scene_id)
    graph = str(scene_graph_iri(scene_id))
    with pytest.raises(ValidationError):  # a second mass: the shapes refuse the whole change
        store.add(scene_id, [(AKB.mug0, RDFS_LABEL, Literal("mug")), (AKB.mug0, AKB.mass, Literal(0.4))])
    with pytest.raises(KBError):  # a label Oxigraph refuses: nothing goes, the ground triple neither
        store.add(scene_id, [(AKB.mug0, RDFS_LABEL, Literal("mug")), (BNode("not a label"), RDF.type, AKB.Gripper)])
    with pytest.raises(ValidationError, match="shared store's own"):
        store.add(scene_id, [(URIRef(SKOLEM_BASE + "x"), RDF.type, AKB.Mug)])
    assert store.version(scene_id) == before
    assert store.triples(scene_id) == set(MUG) == store.mirror.triples(graph)
    assert RemoteStore(oxigraph.url, lock_dir=locks).triples(scene_id) == set(MUG)
    store.close()


def test_an_update_on_a_stale_version_changes_nothing(oxigraph, locks, scene_id):
    """What a writer outside the lock meets: the update is conditional on the version it was validated against."""
    store = RemoteStore(oxigraph.url, lock_dir=locks)
    store.add(scene_id, MUG)
    v1 = store.version(scene_id)
    store.add(scene_id, [(AKB.mug0, RDFS_LABEL, Literal("one"))])
    v2 = store.version(scene_id)
    assert v2.number == v1.number + 1 and v2.tokens != v1.tokens
    iri = scene_graph_iri(scene_id)
    line = f"<{AKB.mug0}> <{RDFS_LABEL}> \"stale\" .\n"
    store.client.update(commit_update(iri, v1, Version(v1.number + 1, ("stale",)), [line], [], clear=True))
    store.client.update(commit_update(iri, None, Version(1, ("new",)), [line], [], clear=True))  # "create" it
    assert store.version(scene_id) == v2
    assert RemoteStore(oxigraph.url, lock_dir=locks).triples(scene_id) == set(MUG) | {
        (AKB.mug0, RDFS_LABEL, Literal("one"))}
    store.close()


def test_presence_is_checked_with_the_write(oxigraph, locks, scene_id):
    a, b = RemoteStore(oxigraph.url, lock_dir=locks), RemoteStore(oxigraph.url, lock_dir=locks)
    tx = Transaction(scene_id)
    tx.must_exist = True
    with pytest.raises(SceneMissing):
        a.commit(tx)
    a.add(scene_id, MUG)
    assert b.refresh(scene_id) and scene_id in b.scenes()
    tx = Transaction(scene_id)
    tx.must_exist = False
    tx.add_all(MUG)
    with pytest.raises(SceneExists):
        b.commit(tx)
    b.drop(scene_id)
    assert not a.refresh(scene_id) and a.triples(scene_id) == set() and scene_id not in a.scenes()
    a.create(scene_id)  # an empty scene exists, with a version
    assert b.refresh(scene_id) and b.size(scene_id) == 0 and b.version(scene_id).number == 1
    a.close()
    b.close()


def test_a_scene_dropped_elsewhere_leaves_this_mirror(oxigraph, locks, engine, scene_id):
    here = RemoteStore(oxigraph.url, engine=engine, lock_dir=locks)
    there = RemoteStore(oxigraph.url, lock_dir=locks)
    here.add(scene_id, MUG)
    assert engine.query("has_part(mug0, P)", scene=scene_id).rows
    there.drop(scene_id)
    assert not here.refresh(scene_id)
    assert not engine.query("has_part(mug0, P)", scene=scene_id).rows
    here.close()
    there.close()


def test_skolem_iris_carry_any_label_oxigraph_takes():
    for label in ("edge7", "N3f2a", "a-b.c_d", "é1"):
        iri = skolem(BNode(label))
        assert iri.startswith(SKOLEM_BASE) and " " not in iri
    with pytest.raises(KBError, match="not one Oxigraph accepts"):
        skolem(BNode("not a label"))


@pytest.mark.parametrize("url, loopback", [
    ("http://127.0.0.1:7878", True), ("http://localhost:7878", True), ("http://[::1]:7878", True),
    ("http://127.3.4.5:1", True), ("http://10.0.0.7:7878", False), ("http://store.example:7878", False),
])
def test_which_urls_are_loopback(url, loopback):
    assert Endpoint.parse(url).is_loopback() is loopback


@pytest.mark.parametrize("url", ["ftp://h:1", "127.0.0.1:7878", "http://", "http://h:1/?q=1", "http://u:p@h:1",
                                 "http://h:99999"])
def test_bad_store_urls_say_what_is_wrong(url):
    with pytest.raises(ValueError, match="(?i)store URL|port"):
        Endpoint.parse(url)


WRITER = """
import sys
from rdflib import Literal, URIRef
from affordkb.kb.remote_store import RemoteStore
url, locks, scene, who, n = sys.argv[1:6]
store = RemoteStore(url, lock_dir=locks, validate=False)
label = URIRef("http://www.w3.org/2000/01/rdf-schema#label")
print("ready", flush=True)
sys.stdin.readline()  # all start together
for i in range(int(n)):
    store.add(scene, [(URIRef(f"urn:akb-test:{who}/{i}"), label, Literal(str(i)))])
print("done", flush=True)
"""


def test_writes_from_four_processes_to_one_scene_are_serialised(oxigraph, locks, scene_id):
    """Four processes commit to one scene as fast as they can. Oxigraph runs each update on a snapshot and does
    not check it against updates that committed meanwhile, so without the write lock two commits that read the
    same version both land (both validated against a base that is not the one they apply to) and the version
    counts fewer commits than there were; with it, every commit has a version of its own, all triples are there."""
    import subprocess

    RemoteStore(oxigraph.url, lock_dir=locks).create(scene_id)
    n, procs = 40, []
    for who in "abcd":
        procs.append(subprocess.Popen([sys.executable, "-c", WRITER, oxigraph.url, str(locks), scene_id, who, str(n)],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True))
    for p in procs:
        assert p.stdout.readline().strip() == "ready"
    for p in procs:
        p.stdin.write("go\n")
        p.stdin.flush()
    for p in procs:
        assert p.stdout.readline().strip() == "done"
        assert p.wait(timeout=120) == 0
    store = RemoteStore(oxigraph.url, lock_dir=locks)
    assert store.size(scene_id) == 4 * n
    assert store.version(scene_id).number == 1 + 4 * n and len(store.version(scene_id).tokens) == 1
    store.close()


def test_the_embedded_store_checks_presence_too(scene_id):
    store = Store()
    tx = Transaction(scene_id)
    tx.must_exist = True
    with pytest.raises(SceneMissing):
        store.commit(tx)
    store.add(scene_id, MUG)
    tx = Transaction(scene_id)
    tx.must_exist = False
    with pytest.raises(SceneExists):
        store.commit(tx)
    assert store.triples(scene_id) == set(MUG)
