"""Bad input gets a clear error naming what was wrong, a non-zero exit, and leaves the store as it was."""

import subprocess
import sys

import pytest

from affordkb.kb.errors import LoadError, QueryError, ValidationError
from affordkb.kb.namespace import scene_graph_iri

PREFIX = "@prefix akb: <https://w3id.org/affordkb#> .\n"
GOOD = PREFIX + "akb:mug0 a akb:Mug ; akb:hasPart akb:mug0_handle .\nakb:mug0_handle a akb:Handle .\n"
EDGE = PREFIX + "akb:r1 a akb:CollisionRisk ; akb:source akb:mug0 ; akb:target akb:mug0 ; akb:riskScore {} .\n"

BAD_WRITES = {
    "risk_negative": (EDGE.format("-1.0e0"), "must be >= 0"),
    "risk_high": (EDGE.format('"high"'), "not a well-formed xsd:double"),
    "risk_ill_typed": (EDGE.format('"high"^^<http://www.w3.org/2001/XMLSchema#double>'), "not a well-formed"),
    "unknown_category": (PREFIX + "akb:x0 a akb:Spaceship .", "unknown category"),
    "typo_property": (PREFIX + "akb:mug0 akb:riskscore 1.0e0 .", "did you mean akb:riskScore"),
    "confidence_above_one": (PREFIX + "akb:mug0 akb:confidence 1.5e0 .", "must be <= 1"),
    "part_without_class": (PREFIX + "akb:mug0 akb:hasPart akb:thing .", "part class"),
    "edge_without_target": (PREFIX + "akb:r1 a akb:CollisionRisk ; akb:source akb:mug0 ; akb:riskScore 0.5e0 .",
                            "at least 1"),
    # Non-finite numbers pass ">= 0" and the datatype, then break every rule that computes with them.
    "risk_inf": (EDGE.format('"INF"^^<http://www.w3.org/2001/XMLSchema#double>'), "not a finite number"),
    "risk_overflow": (EDGE.format("1e400"), "not a finite number"),
    "risk_nan": (EDGE.format('"NaN"^^<http://www.w3.org/2001/XMLSchema#double>'), "not a finite number"),
    "mass_float_inf": (PREFIX + 'akb:mug0 akb:mass "-INF"^^<http://www.w3.org/2001/XMLSchema#float> .',
                       "not a finite number"),
    "decimal_inf": (PREFIX + 'akb:mug0 akb:friction "INF"^^<http://www.w3.org/2001/XMLSchema#decimal> .',
                    "not a finite number"),
    "any_property_inf": (PREFIX + 'akb:mug0 <https://example.org/weight> "INF"^^'
                         '<http://www.w3.org/2001/XMLSchema#double> .', "not a finite number"),
}


def _state(store, scene):
    return store.triples(scene), store.mirror.triples(str(scene_graph_iri(scene)))


@pytest.mark.parametrize("case", sorted(BAD_WRITES))
def test_shape_violation_leaves_store_as_it_was(store, scene_id, case):
    store.load(scene_id, data=GOOD, format="turtle")
    before = _state(store, scene_id)
    text, expected = BAD_WRITES[case]
    with pytest.raises(ValidationError) as e:
        store.load(scene_id, data=text, format="turtle")
    assert expected in str(e.value)
    assert _state(store, scene_id) == before


def test_malformed_turtle_names_file_and_line(store, scene_id, tmp_path):
    store.load(scene_id, data=GOOD, format="turtle")
    before = _state(store, scene_id)
    bad = tmp_path / "broken.ttl"
    bad.write_text(PREFIX + "akb:a a akb:Mug .\nakb:b a akb:Cup akb:Bowl .\nakb:c a akb:Box .\n")
    with pytest.raises(LoadError) as e:
        store.load(scene_id, path=bad)
    assert str(bad) in str(e.value) and ":3:" in str(e.value)
    assert _state(store, scene_id) == before


def test_missing_file(store, scene_id, tmp_path):
    with pytest.raises(LoadError, match="no such file"):
        store.load(scene_id, path=tmp_path / "absent.ttl")


def test_query_syntax_error_names_position(engine):
    with pytest.raises(QueryError) as e:
        engine.query("grasp_part(pouring, mug0, P")
    assert e.value.kind == "syntax" and e.value.details["line"] == 1 and e.value.details["column"] > 1


def test_unknown_predicate(engine):
    with pytest.raises(QueryError, match="nosuch_predicate/1") as e:
        engine.query("nosuch_predicate(X)")
    assert e.value.kind == "unknown_predicate"


def test_limits_stop_runaway_goals(engine):
    with pytest.raises(QueryError) as e:
        engine.query("repeat, fail", time_limit=0.3, inference_limit=10**12)
    assert e.value.kind == "time_limit"
    with pytest.raises(QueryError) as e:
        engine.query("between(1, inf, _), fail", inference_limit=100_000)
    assert e.value.kind == "inference_limit"
    assert engine.query("true")  # the engine still answers


@pytest.mark.parametrize("case", ["risk_negative", "risk_high", "unknown_category"])
def test_cli_load_rejects_with_nonzero_exit(tmp_path, cli_env, case):
    f = tmp_path / f"{case}.ttl"
    f.write_text(GOOD + BAD_WRITES[case][0].replace(PREFIX, ""))
    store_dir = tmp_path / "store"
    r = subprocess.run([sys.executable, "-m", "affordkb.cli", "load", str(f), "--store", str(store_dir)],
                       capture_output=True, text=True, env=cli_env, timeout=120)
    assert r.returncode == 2
    assert str(f) in r.stderr and BAD_WRITES[case][1] in r.stderr
    listing = subprocess.run([sys.executable, "-m", "affordkb.cli", "export", "--store", str(store_dir), case],
                             capture_output=True, text=True, env=cli_env, timeout=120)
    assert listing.returncode == 2 and "no scene" in listing.stderr  # nothing was stored


def test_cli_query_syntax_error(cli_env):
    r = subprocess.run([sys.executable, "-m", "affordkb.cli", "query", "foo(X"],
                       capture_output=True, text=True, env=cli_env, timeout=120)
    assert r.returncode == 2 and "Syntax error" in r.stderr


def test_iri_that_n_triples_cannot_carry_is_refused(store, scene_id):
    from rdflib import RDF, URIRef

    from affordkb.kb.namespace import AKB

    with pytest.raises(ValidationError, match="holds a space"):
        store.add(scene_id, [(URIRef("https://example.org/my mug"), RDF.type, AKB.Mug)])
    assert store.triples(scene_id) == set()


def test_cyclic_answer_is_refused_and_the_engine_goes_on(engine):
    with pytest.raises(QueryError) as e:
        engine.query("X = f(X)", time_limit=2.0)
    assert "acyclic" in str(e.value) or e.value.kind == "domain_error"
    assert engine.query("true")


def test_a_closed_engine_says_so():
    from affordkb.kb.engine import PrologEngine
    from affordkb.kb.errors import KBError

    e = PrologEngine(load_kb=False)
    assert e.query("X = 1").rows == [{"X": 1}]
    e.close()
    with pytest.raises(KBError, match="closed"):
        e.query("true")


def test_a_reply_python_cannot_read_is_a_query_error():
    from affordkb.kb.engine import PrologEngine

    def reply(answer: str) -> str:
        return '{"ok": true, "vars": ["X"], "answers": [[' + answer + ']], "more": false}'

    with pytest.raises(QueryError, match="digits") as e:  # past int's 4300 digits
        PrologEngine.answers(reply("1" * 5000))
    assert e.value.kind == "resource_error"
    with pytest.raises(QueryError, match="nested too deeply") as e:
        PrologEngine.answers(reply("[" * 5000 + "]" * 5000))
    assert e.value.kind == "resource_error"
    with pytest.raises(QueryError) as e:
        PrologEngine.answers("not json")
    assert e.value.kind == "unreadable_answer"


def test_a_bounded_submit_is_refused_when_the_queue_is_full(engine):
    import threading

    from affordkb.kb.errors import EngineBusy

    started, release = threading.Event(), threading.Event()
    running = engine.submit(lambda: started.set() or release.wait(10))  # holds the engine thread
    try:
        assert started.wait(10)
        waiting = engine.submit(lambda: 1, queue_max=1)
        with pytest.raises(EngineBusy) as e:
            engine.submit(lambda: 2, queue_max=1)
        assert e.value.limit == 1 and e.value.waiting >= 1
        internal = engine.submit(lambda: 3)  # no bound: the store's writes are never refused
    finally:
        release.set()
    assert running.result(timeout=10) and waiting.result(timeout=10) == 1 and internal.result(timeout=10) == 3
    assert engine.submit(lambda: 4, queue_max=1).result(timeout=10) == 4
