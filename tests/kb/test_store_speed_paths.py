"""The fast paths of issue 17 keep the contract: after every commit, accepted or refused, the Prolog mirror
holds exactly the store's triples; a refused write names what was wrong and changes neither. Real SWI-Prolog."""

import random

import pytest
from rdflib import RDF, BNode, Literal, URIRef
from rdflib.namespace import XSD

from affordkb.kb.errors import ValidationError
from affordkb.kb.namespace import AKB, scene_graph_iri
from affordkb.kb.terms import ntriples

RDFS_LABEL = URIRef("http://www.w3.org/2000/01/rdf-schema#label")


def bulk_scene(n_objects: int, seed: int = 0) -> list:
    """Objects with parts, poses and risk edges: numbers in several spellings, a language tag, blank nodes."""
    rng = random.Random(seed)
    out = []
    objects = [AKB[f"mug{i}"] for i in range(n_objects)]
    for i, o in enumerate(objects):
        handle = AKB[f"mug{i}_handle"]
        out += [(o, RDF.type, AKB.Mug), (o, AKB.hasPart, handle), (handle, RDF.type, AKB.Handle),
                (o, AKB.mass, Literal(f"{rng.uniform(0.05, 1.5):.3f}", datatype=XSD.double, normalize=False)),
                (o, AKB.position, Literal(f"{rng.uniform(-.4, .4):.4f} 0.1 0.8", datatype=AKB.Vector3)),
                (o, RDFS_LABEL, Literal(f"tasse {i}", lang="fr"))]
    for i, o in enumerate(objects):
        e = BNode(f"edge{i}")
        out += [(e, RDF.type, AKB.CollisionRisk), (e, AKB.source, o), (e, AKB.target, objects[(i + 1) % n_objects]),
                (e, AKB.riskScore, Literal("0.50e0" if i % 2 else "0.5", datatype=XSD.double, normalize=False)),
                (e, AKB.time, Literal(0.0))]
    return out


def mirrored(store, scene_id) -> set:
    return store.mirror.triples(str(scene_graph_iri(scene_id)))


def test_bulk_load_from_ntriples_file_mirror_equals_store(store, scene_id, tmp_path):
    path = tmp_path / "scene.nt"
    path.write_text(ntriples(bulk_scene(300)))
    report = store.load(scene_id, path=path, replace=True)
    assert report.size == len(store.triples(scene_id)) == 300 * 11
    assert mirrored(store, scene_id) == store.triples(scene_id)
    # Replacing it with another load leaves exactly the new triples in both.
    path.write_text(ntriples(bulk_scene(120, seed=1)))
    store.load(scene_id, path=path, replace=True)
    assert len(store.triples(scene_id)) == 120 * 11
    assert mirrored(store, scene_id) == store.triples(scene_id)


def test_rejected_bulk_load_names_the_bad_triple_and_changes_nothing(store, scene_id, tmp_path):
    path = tmp_path / "scene.nt"
    path.write_text(ntriples(bulk_scene(200)))
    store.load(scene_id, path=path, replace=True)
    before_store, before_mirror = store.triples(scene_id), mirrored(store, scene_id)
    assert before_store == before_mirror
    bad = bulk_scene(250, seed=2)
    bad[1234] = (AKB.mug7, AKB.masss, Literal(0.3))  # an unknown property, deep inside the file
    bad.append((BNode("edge3"), AKB.riskScore, Literal(-1.0)))  # and a second score, negative
    path.write_text(ntriples(bad))
    with pytest.raises(ValidationError) as err:
        store.load(scene_id, path=path, replace=True)
    text = str(err.value)
    assert "akb:masss" in text and "did you mean akb:mass" in text
    assert "riskScore" in text and "at most 1" in text and ">= 0" in text
    assert str(path) in text  # which file
    assert store.triples(scene_id) == before_store
    assert mirrored(store, scene_id) == before_mirror


def test_control_steps_keep_the_mirror_exact_and_a_bad_step_changes_nothing(store, scene_id):
    triples = bulk_scene(20)
    store.replace(scene_id, triples)
    edges = [BNode(f"edge{i}") for i in range(5)]
    current = {e: next(o for s, p, o in triples if s == e and p == AKB.riskScore) for e in edges}
    for step in range(1, 6):
        with store.transaction(scene_id) as tx:
            for k, e in enumerate(edges):
                new = Literal(f"0.{step}{k}e0", datatype=XSD.double, normalize=False)
                tx.remove((e, AKB.riskScore, current[e]))
                tx.add((e, AKB.riskScore, new))
                current[e] = new
        assert mirrored(store, scene_id) == store.triples(scene_id)
    before = store.triples(scene_id)
    # A second score on an edge (its old one kept) breaks sh:maxCount 1: refused, both as they were.
    with pytest.raises(ValidationError) as err:
        store.add(scene_id, [(edges[2], AKB.riskScore, Literal(0.9))])
    assert "_:edge2" in str(err.value) and "at most 1" in str(err.value)
    assert store.triples(scene_id) == before == mirrored(store, scene_id)
    # Removing an edge's only score in a commit that also changes another node: refused as a whole.
    with pytest.raises(ValidationError) as err:
        with store.transaction(scene_id) as tx:
            tx.remove((edges[0], AKB.riskScore, current[edges[0]]))
            tx.remove((edges[1], AKB.time, Literal(0.0)))
            tx.add((edges[1], AKB.time, Literal(1.0)))
    assert "_:edge0" in str(err.value) and "at least 1" in str(err.value)
    assert store.triples(scene_id) == before == mirrored(store, scene_id)


def test_a_removal_and_an_addition_at_one_subject_are_judged_together(store, scene_id):
    """The store's membership checks and the validated view share their lookups: a removal seen by one and not
    the other would let a count through or refuse a good change."""
    store.replace(scene_id, bulk_scene(3))
    e = BNode("edge1")
    old = next(o for s, p, o in store.triples(scene_id) if s == e and p == AKB.riskScore)
    with store.transaction(scene_id) as tx:  # swap the score: one value before and after
        tx.remove((e, AKB.riskScore, old))
        tx.add((e, AKB.riskScore, Literal(0.25)))
    assert (e, AKB.riskScore, Literal(0.25)) in store.triples(scene_id)
    with store.transaction(scene_id) as tx:  # removing what is not there and adding what is: no change
        tx.remove((e, AKB.riskScore, old))
        tx.add((e, AKB.riskScore, Literal(0.25)))
    assert mirrored(store, scene_id) == store.triples(scene_id)


def test_rules_read_a_bulk_loaded_scene(store, engine, scene_id, tmp_path):
    path = tmp_path / "scene.nt"
    path.write_text(ntriples(bulk_scene(30)))
    store.load(scene_id, path=path, replace=True)
    rows = engine.query("grasp_part(pouring, mug4, P)", scene=scene_id).rows
    assert rows == [{"P": AKB.mug4_handle}]
    iri = engine.query(f"grasp_part(pouring, '{AKB.mug4}', P)", scene=scene_id).rows  # a full IRI
    assert iri == rows
    assert engine.query("grasp_part(pouring, akb:mug4, P)", scene=scene_id).rows == rows  # a prefixed name


def test_answers_keep_text_exact_through_the_json_writer(store, engine, scene_id):
    label = 'tasse "à" café\\\n\t\u0001 \U0001F37A'
    store.add(scene_id, [(AKB.mug0, RDF.type, AKB.Mug), (AKB.mug0, RDFS_LABEL, Literal(label, lang="fr"))])
    rows = engine.query(f"triple(akb:mug0, '{RDFS_LABEL}', L)", scene=scene_id).rows
    assert [str(r["L"]) for r in rows] == [label]
    assert engine.query("X = [1, 2.5, \"s\", a, f(b)]").rows[0]["X"][:3] == [1, 2.5, "s"]
