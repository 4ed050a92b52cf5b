"""The store: transactions, formats, the on-disk store, and the exact mirror into Prolog."""

from exact_terms import MUG, RDFS_LABEL, edge, tricky
from rdflib import RDF, BNode, Graph, Literal, URIRef
from rdflib.compare import isomorphic
from rdflib.namespace import XSD

from affordkb.kb.errors import KBError
from affordkb.kb.namespace import AKB, scene_graph_iri
from affordkb.kb.store import Store


def test_round_trip_is_exact(store, scene_id):
    """IRIs, blank nodes, typed and language-tagged literals reach Prolog and come back unchanged."""
    b = BNode("edge7")
    triples = MUG + [
        (b, RDF.type, AKB.CollisionRisk), (b, AKB.source, AKB.mug0), (b, AKB.target, AKB.mug0),
        (b, AKB.riskScore, Literal("0.850", datatype=XSD.double, normalize=False)),  # lexical form kept, not 0.85
        (AKB.mug0, URIRef("http://www.w3.org/2000/01/rdf-schema#label"), Literal("tasse à café", lang="fr")),
        (AKB.mug0, URIRef("http://www.w3.org/2000/01/rdf-schema#comment"), Literal('say "hi"\nnew line \\ ok')),
        (AKB.mug0, AKB.centreOfMass, Literal("0 0 0.05", datatype=AKB.Vector3)),
        (AKB.mug0, URIRef("http://example.org/x#count"), Literal(3)),
        (AKB.mug0, URIRef("http://example.org/x#ok"), Literal(True)),
    ]
    store.add(scene_id, triples)
    assert store.mirror.triples(str(scene_graph_iri(scene_id))) == set(triples)


def test_diff_reaches_prolog(store, engine, scene_id):
    store.add(scene_id, MUG)
    assert engine.query("has_part(mug0, P)", scene=scene_id).rows == [{"P": AKB.mug0_handle}]
    with store.transaction(scene_id) as tx:
        tx.remove((AKB.mug0, AKB.hasPart, AKB.mug0_handle))
        tx.add((AKB.mug0_handle, AKB.partOf, AKB.mug0))
    assert engine.query("has_part(mug0, P)", scene=scene_id).rows == [{"P": AKB.mug0_handle}]
    store.remove(scene_id, [(AKB.mug0_handle, AKB.partOf, AKB.mug0)])
    assert not engine.query("has_part(mug0, P)", scene=scene_id)
    assert store.mirror.triples(str(scene_graph_iri(scene_id))) == store.triples(scene_id)


def test_replace_and_drop(store, engine, scene_id):
    store.add(scene_id, MUG)
    store.replace(scene_id, [(AKB.box0, RDF.type, AKB.Box)])
    assert store.triples(scene_id) == {(AKB.box0, RDF.type, AKB.Box)}
    assert [r["O"] for r in engine.query("object(O)", scene=scene_id)] == [AKB.box0]
    store.drop(scene_id)
    assert scene_id not in store.scenes()
    assert not engine.query("object(O)", scene=scene_id)


def test_scenes_are_separate(store, engine, scene_id):
    store.add(scene_id + "a", MUG)
    store.add(scene_id + "b", [(AKB.box0, RDF.type, AKB.Box)])
    assert [r["O"] for r in engine.query("object(O)", scene=scene_id + "b")] == [AKB.box0]


def test_formats_round_trip(store, scene_id):
    store.add(scene_id, MUG + [(BNode(), RDF.type, AKB.Gripper)])
    original = Graph()
    for t in store.triples(scene_id):
        original.add(t)
    for fmt in ("turtle", "nt", "json-ld"):
        text = store.export(scene_id, fmt)
        other = Store(engine=None)
        other.load("x", data=text, format=fmt)
        back = Graph()
        for t in other.triples("x"):
            back.add(t)
        assert isomorphic(original, back), fmt


def test_on_disk_store_survives_restart(tmp_path, engine, scene_id):
    s1 = Store(directory=tmp_path, engine=None)
    s1.add(scene_id, MUG)
    s1.close()
    s2 = Store(directory=tmp_path, engine=engine)  # reopening mirrors the stored scenes into Prolog
    assert s2.triples(scene_id) == set(MUG)
    assert engine.query("grasp_part(pick_and_place, mug0, P)", scene=scene_id) is not None
    assert engine.query("has_part(mug0, P)", scene=scene_id).rows == [{"P": AKB.mug0_handle}]
    s2.close()


def test_the_paper_query(store, engine, scene_id):
    """Sec. III-B as written:
    object(cup0), hasPart(cup0, ?part), affordance(?part, grasp), collision_free(?part, scene)."""
    store.load(scene_id, data="""@prefix akb: <https://w3id.org/affordkb#> .
        akb:cup0 a akb:Cup ; akb:hasPart akb:cup0_body, akb:cup0_rim .
        akb:cup0_body a akb:Body .  akb:cup0_rim a akb:Rim .""", format="turtle")
    rows = engine.query("object(cup0), has_part(cup0, P), affordance(P, grasp), collision_free(P, scene)",
                        scene=scene_id).rows
    assert rows == [{"P": AKB.cup0_body}]


def test_control_characters_and_string_types_round_trip(store, scene_id):
    from rdflib import RDFS

    triples = MUG + [(AKB.mug0, RDFS.label, Literal("mug\x00zero\ttab")),
                     (AKB.mug0, RDFS.comment, Literal("typed", datatype=XSD.string))]
    store.add(scene_id, triples)
    # RDF 1.1: "typed"^^xsd:string is the plain literal "typed"; both sides keep the plain one.
    assert (AKB.mug0, RDFS.comment, Literal("typed")) in store.triples(scene_id)
    assert store.mirror.triples(str(scene_graph_iri(scene_id))) == store.triples(scene_id)


def test_removing_a_plain_literal_keeps_its_language_twin(store, scene_id):
    from rdflib import RDFS

    store.add(scene_id, MUG + [(AKB.mug0, RDFS.label, Literal("mug")),
                               (AKB.mug0, RDFS.label, Literal("mug", lang="en"))])
    store.remove(scene_id, [(AKB.mug0, RDFS.label, Literal("mug"))])
    assert (AKB.mug0, RDFS.label, Literal("mug", lang="en")) in store.triples(scene_id)
    assert store.mirror.triples(str(scene_graph_iri(scene_id))) == store.triples(scene_id)


# ---------------------------------------------------------------------- on disk (Oxigraph)


def test_on_disk_round_trip_is_exact_across_restart(tmp_path, engine, scene_id):
    """Each commit is a SPARQL update: IRIs, blank-node labels, language tags, datatypes and escapes survive
    it and a reopening, in the store and in the mirror rebuilt from it. (Oxigraph keeps numbers by value:
    "0.850"^^xsd:double comes back as "0.85", so the numbers here are written in their canonical form.)"""
    a, b = BNode("edge7"), BNode()
    triples = tricky(a, b)
    s1 = Store(directory=tmp_path, engine=engine)
    s1.add(scene_id, triples)
    with s1.transaction(scene_id) as tx:  # one edge's score changes; the other blank node keeps its own
        tx.remove((a, AKB.riskScore, Literal("0.85", datatype=XSD.double)))
        tx.add((a, AKB.riskScore, Literal("0.25", datatype=XSD.double)))
    expected = (set(triples) - {(a, AKB.riskScore, Literal("0.85", datatype=XSD.double))}) | {
        (a, AKB.riskScore, Literal("0.25", datatype=XSD.double))}
    assert s1.triples(scene_id) == expected
    assert s1.mirror.triples(str(scene_graph_iri(scene_id))) == expected
    s1.close()
    s2 = Store(directory=tmp_path, engine=engine)
    assert s2.triples(scene_id) == expected
    assert s2.mirror.triples(str(scene_graph_iri(scene_id))) == expected
    s2.close()


class _Writes:
    """Stands in for the pyoxigraph store and notes every call that writes."""

    WRITES = {"add", "add_graph", "bulk_extend", "bulk_load", "clear", "clear_graph", "extend", "load", "remove",
              "remove_graph", "update"}

    def __init__(self, inner) -> None:
        self.inner, self.calls = inner, []

    def __getattr__(self, name: str):
        if name in self.WRITES:
            self.calls.append(name)
        return getattr(self.inner, name)


def test_on_disk_each_write_is_one_oxigraph_transaction(tmp_path, engine, scene_id):
    """Removals, additions, the scene's marker, replace and drop: each one update (one RocksDB write batch),
    which a kill -9 leaves whole or absent (tests/api/test_durability.py kills a real server to show it)."""
    store = Store(directory=tmp_path, engine=engine)
    spy = _Writes(store._oxigraph)
    store._oxigraph = store.dataset.store._store = spy  # what Store writes through and what rdflib reads through
    old = [(URIRef(f"urn:x:{i}"), RDFS_LABEL, Literal(f"old {i}")) for i in range(600)]
    new = [(URIRef(f"urn:x:{i}"), RDFS_LABEL, Literal(f"new {i}")) for i in range(600)]
    for write in (lambda: store.add(scene_id, MUG + old + edge(BNode(), "0.5")),
                  lambda: store.commit(_tx(scene_id, add=new, remove=old)),
                  lambda: store.replace(scene_id, MUG),
                  lambda: store.add(scene_id + "_empty", []),
                  lambda: store.drop(scene_id)):
        spy.calls.clear()
        write()
        assert spy.calls == ["update"]
    assert store.scenes() == [scene_id + "_empty"]
    store.close()
    del spy  # the last reference to the pyoxigraph store: RocksDB lets the directory go
    assert Store(directory=tmp_path, engine=None).scenes() == [scene_id + "_empty"]  # an empty scene persists


def _tx(scene: str, add, remove):
    from affordkb.kb.store import Transaction

    tx = Transaction(scene)
    tx.add_all(add)
    tx.remove_all(remove)
    return tx


def test_on_disk_failed_write_leaves_store_and_mirror_as_they_were(tmp_path, engine, scene_id):
    store = Store(directory=tmp_path, engine=engine)
    store.add(scene_id, MUG)
    bad = BNode("not a label")  # Oxigraph refuses it: the whole commit fails, the ground triples too
    try:
        store.add(scene_id, [(AKB.mug0, RDFS_LABEL, Literal("mug")), (bad, RDF.type, AKB.Gripper)])
    except KBError:
        pass
    else:
        raise AssertionError("the commit should have failed")
    assert store.triples(scene_id) == set(MUG)
    assert store.mirror.triples(str(scene_graph_iri(scene_id))) == set(MUG)
    store.close()
