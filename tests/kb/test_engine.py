"""The engine thread: Python values out, many callers at once, no nested-query errors."""

from concurrent.futures import ThreadPoolExecutor

from rdflib import RDF, Literal, URIRef

from affordkb.kb.namespace import AKB
from affordkb.kb.terms import Term


def test_answers_are_python_values(store, engine, scene_id):
    store.add(scene_id, [(AKB.mug0, RDF.type, AKB.Mug), (AKB.mug0, AKB.mass, Literal(0.35))])
    row = engine.query('triple(akb:mug0, akb:mass, M), X = f("text", 3, [a]), atom_length(abc, N)',
                       scene=scene_id).rows[0]
    assert row["M"] == 0.35 and isinstance(row["M"], float)
    assert row["X"] == Term("f", ("text", 3, ["a"]))
    assert row["N"] == 3
    found = engine.query("object(O)", scene=scene_id).rows[0]["O"]
    assert isinstance(found, URIRef) and found == AKB.mug0
    for v in (*row.values(), found):
        assert not isinstance(v, bytes)


def test_limit_and_more(engine):
    a = engine.query("between(1, 10, X)", limit=3)
    assert [r["X"] for r in a] == [1, 2, 3] and a.more
    assert not engine.query("between(1, 3, X)", limit=3).more


def test_concurrent_callers(store, engine, scene_id):
    store.add(scene_id, [(AKB.mug0, RDF.type, AKB.Mug), (AKB.mug0, AKB.hasPart, AKB.mug0_handle),
                         (AKB.mug0_handle, RDF.type, AKB.Handle)])

    def ask(i):
        return engine.query("grasp_part(pouring, mug0, P)", scene=scene_id).rows

    with ThreadPoolExecutor(16) as pool:
        results = list(pool.map(ask, range(400)))
    assert all(r == [{"P": AKB.mug0_handle}] for r in results)
