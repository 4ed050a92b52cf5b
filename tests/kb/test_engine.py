"""The engine thread: Python values out, many callers at once, no nested-query errors."""

import threading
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


def test_readers_prove_sandboxed_goals_and_see_every_acknowledged_write(store, engine, scene_id, monkeypatch):
    """With reader threads (what `affordkb serve` starts), sandboxed goals run there, side by side, and each sees
    every write that was acknowledged before it was asked; trusted goals and writes stay on the engine thread."""
    engine.start_readers(2)
    assert engine.readers == 2
    where: list[str] = []
    call = engine._call_text

    def spy(module, name, args, out=True):  # noqa: ANN001
        where.append(f"{name} {threading.current_thread().name}")
        return call(module, name, args, out)

    monkeypatch.setattr(engine, "_call_text", spy)
    store.add(scene_id, [(AKB.mug0, RDF.type, AKB.Mug), (AKB.mug0, AKB.hasPart, AKB.mug0_handle),
                         (AKB.mug0_handle, RDF.type, AKB.Handle)])
    for k in range(30):  # a write, then a goal asked after its acknowledgement: the goal sees it
        part = AKB[f"mug0_part{k}"]
        store.add(scene_id, [(AKB.mug0, AKB.hasPart, part), (part, RDF.type, AKB.Body)])
        rows = engine.query(f"has_part(mug0, '{part}')", scene=scene_id, sandboxed=True).rows
        assert rows == [{}], k
    engine.query("true", scene=scene_id)
    readers = {w.split()[1] for w in where if w.startswith("py_safe_query")}
    assert readers and all(t.startswith("prolog-reader-") for t in readers)
    assert all(w.endswith("prolog-engine") for w in where if not w.startswith("py_safe_query"))

    def ask(i):
        return engine.query("grasp_part(pouring, mug0, P)", scene=scene_id, sandboxed=True).rows

    with ThreadPoolExecutor(8) as pool:
        results = list(pool.map(ask, range(200)))
    assert all(r == [{"P": AKB.mug0_handle}] for r in results)
