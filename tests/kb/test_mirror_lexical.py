"""Literals keep their lexical form: file -> store -> Prolog mirror -> back, in exports, and as numbers in the rules.

rdflib rewrites literals into a canonical form as it parses ("1." and "1"^^xsd:decimal both "1", 007 "7"), and rdf_db
shares one stored literal among numeric literals of equal value ("1.0"^^xsd:decimal read back as "1"): either made
distinct terms of a file one. Neither may.
"""

from __future__ import annotations

import pytest
from rdflib import Literal, URIRef
from rdflib.namespace import XSD

from affordkb.kb.namespace import scene_graph_iri
from affordkb.kb.rdf_input import parse_rdf
from affordkb.kb.store import Store

X = "http://example.org/x#"
# Quoted where Turtle has no bare token for the form ("1." is no Turtle number, "1"^^xsd:decimal would be an
# integer bare), bare where it has one; the same lexical form under two datatypes on one predicate too.
TURTLE = """@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
@prefix x: <http://example.org/x#> .
x:a x:decimal "1"^^xsd:decimal, 1.0, "1."^^xsd:decimal, 1.000000000 ;
    x:integer 007, +7, "7"^^xsd:integer, "-0"^^xsd:integer ;
    x:double 1e0, "1.0E0"^^xsd:double, "0.850"^^xsd:double ;
    x:float "1e0"^^xsd:float, "1.0"^^xsd:float, "01.50"^^xsd:float ;
    x:int "07"^^xsd:int, "7"^^xsd:int ;
    x:boolean "1"^^xsd:boolean, true, "0"^^xsd:boolean, false ;
    x:mixed "1"^^xsd:integer, "1"^^xsd:decimal, "1"^^xsd:int, "1"^^xsd:boolean, "1", "1"^^xsd:double .
"""
EXPECTED = {  # predicate -> the (lexical form, datatype) of its objects
    "decimal": {("1", XSD.decimal), ("1.0", XSD.decimal), ("1.", XSD.decimal), ("1.000000000", XSD.decimal)},
    "integer": {("007", XSD.integer), ("+7", XSD.integer), ("7", XSD.integer), ("-0", XSD.integer)},
    "double": {("1e0", XSD.double), ("1.0E0", XSD.double), ("0.850", XSD.double)},
    "float": {("1e0", XSD.float), ("1.0", XSD.float), ("01.50", XSD.float)},
    "int": {("07", XSD.int), ("7", XSD.int)},
    "boolean": {("1", XSD.boolean), ("true", XSD.boolean), ("0", XSD.boolean), ("false", XSD.boolean)},
    "mixed": {("1", XSD.integer), ("1", XSD.decimal), ("1", XSD.int), ("1", XSD.boolean), ("1", None),
              ("1", XSD.double)},
}


def _forms(triples) -> dict[str, set]:
    out: dict[str, set] = {}
    for _, p, o in triples:
        out.setdefault(str(p).removeprefix(X), set()).add((str(o), o.datatype))
    return out


@pytest.fixture
def raw(engine):
    """A store without the shapes (the predicates are example.org's), mirrored into the session's engine."""
    return Store(engine=engine, validate=False)


def test_a_turtle_files_lexical_forms_survive_store_and_mirror(raw, scene_id):
    triples = parse_rdf(data=TURTLE, format="turtle")
    assert _forms(triples) == EXPECTED  # as the file writes them: 26 distinct terms
    raw.load(scene_id, data=TURTLE, format="turtle")
    held = raw.triples(scene_id)
    assert _forms(held) == EXPECTED
    assert raw.mirror.triples(str(scene_graph_iri(scene_id))) == held


def test_removing_and_adding_one_literal_leaves_its_twins(raw, scene_id):
    """rdf_db took "1.0" for "1" (a retract of one removed nothing, or the other): each diff reaches exactly its
    own term, whichever datatype and lexical form its neighbours have."""
    triples = sorted(parse_rdf(data=TURTLE, format="turtle"))
    raw.add(scene_id, triples)
    graph = str(scene_graph_iri(scene_id))
    left = set(triples)
    for t in triples:
        raw.remove(scene_id, [t])
        left.discard(t)
        assert raw.mirror.triples(graph) == raw.triples(scene_id) == left, t
    raw.add(scene_id, triples[::-1])
    assert raw.mirror.triples(graph) == set(triples)


def test_other_formats_keep_lexical_forms():
    nt = "".join(f'<{X}a> <{X}p> "{lex}"^^<{dt}> .\n' for lex, dt in EXPECTED["decimal"] | EXPECTED["integer"])
    assert _forms(parse_rdf(data=nt, format="nt"))["p"] == EXPECTED["decimal"] | EXPECTED["integer"]
    doc = {"@context": {"xsd": str(XSD), "x": X},
           "@id": "x:a", "x:p": [{"@value": "1.0", "@type": "xsd:decimal"}, {"@value": "1.", "@type": "xsd:decimal"},
                                {"@value": "007", "@type": "xsd:integer"}, {"@value": "1", "@type": "xsd:boolean"}]}
    import json

    assert _forms(parse_rdf(data=json.dumps(doc), format="json-ld"))["p"] == {
        ("1.0", XSD.decimal), ("1.", XSD.decimal), ("007", XSD.integer), ("1", XSD.boolean)}


def test_exports_write_lexical_forms_that_read_back_the_same(raw, scene_id):
    raw.load(scene_id, data=TURTLE, format="turtle")
    for fmt in ("turtle", "nt"):
        text = raw.export(scene_id, fmt)
        assert set(parse_rdf(data=text, format=fmt)) == raw.triples(scene_id), fmt
    turtle = raw.export(scene_id, "turtle")
    # Bare only where Turtle reads the bare token back as the same term; rdflib wrote 1. and 1 (a boolean).
    assert '"1."^^xsd:decimal' in turtle and '"1"^^xsd:boolean' in turtle and "007" in turtle


def test_rules_read_the_numbers_of_every_lexical_form(raw, engine, scene_id):
    raw.load(scene_id, data=TURTLE, format="turtle")
    rows = engine.query(f"member(P, [decimal, integer, double, float, int]), atom_concat('{X}', P, Pred), "
                        "triple(S, Pred, V), number_value(V, N)", scene=scene_id).rows
    got = sorted((r["P"], r["N"]) for r in rows)
    assert got == sorted([("decimal", 1.0)] * 4 + [("integer", 7)] * 3 + [("integer", 0)]
                         + [("double", 1.0)] * 2 + [("double", 0.85)] + [("float", 1.0)] * 2 + [("float", 1.5)]
                         + [("int", 7)] * 2)
    assert all(isinstance(r["N"], (int, float)) and not isinstance(r["N"], bool) for r in rows)


RISK = """@prefix akb: <https://w3id.org/affordkb#> .
@prefix xsd: <http://www.w3.org/2001/XMLSchema#> .
akb:mug0 a akb:Mug ; akb:collisionThreshold "0.950"^^xsd:double .
akb:box0 a akb:Box .  akb:bowl0 a akb:Bowl .  akb:plate0 a akb:Plate .
[] a akb:CollisionRisk ; akb:source akb:mug0 ; akb:target akb:box0 ; akb:riskScore "0.850"^^xsd:double ;
   akb:time "1.0E0"^^xsd:double .
[] a akb:CollisionRisk ; akb:source akb:mug0 ; akb:target akb:bowl0 ; akb:riskScore "+9.60E-1"^^xsd:double ;
   akb:time "2"^^xsd:double .
[] a akb:CollisionRisk ; akb:source akb:mug0 ; akb:target akb:bowl0 ; akb:riskScore 0.1e0 ; akb:time 1e0 .
[] a akb:CollisionRisk ; akb:source akb:mug0 ; akb:target akb:plate0 ; akb:riskScore "0.90"^^xsd:double ;
   akb:time "01.0"^^xsd:double .
"""


def test_the_risk_rules_compare_numbers_written_any_way(store, engine, scene_id):
    """Eq. 2's edges, their times and the object's threshold in unusual spellings: the latest edge of a pair counts,
    the largest risk wins, and it is compared with the threshold as a number."""
    store.load(scene_id, data=RISK, format="turtle")
    assert {(str(o), o.datatype) for _, _, o in store.triples(scene_id) if isinstance(o, Literal)} >= {
        ("0.850", XSD.double), ("+9.60E-1", XSD.double), ("01.0", XSD.double), ("0.950", XSD.double)}
    assert store.mirror.triples(str(scene_graph_iri(scene_id))) == store.triples(scene_id)
    ask = lambda goal: engine.query(goal, scene=scene_id).rows  # noqa: E731
    assert ask("collision_threshold(mug0, T)") == [{"T": 0.95}]
    assert sorted((str(r["T"]).rsplit("#")[1], r["R"]) for r in ask("collision_risk(mug0, T, R)")) == [
        ("bowl0", 0.96), ("box0", 0.85), ("plate0", 0.9)]
    assert ask("max_risk(mug0, T, R)") == [{"T": URIRef("https://w3id.org/affordkb#bowl0"), "R": 0.96}]
    assert ask("risk_exceeded(mug0, Why)")[0]["Why"].args[1:] == (0.96, 0.95)
    assert not ask("collision_free(mug0, scene)")


def test_on_disk_the_mirror_holds_what_oxigraph_holds(tmp_path, engine, scene_id):
    """Oxigraph keeps numbers, booleans and dates by value ("1."^^xsd:decimal reads back as "1", "07"^^xsd:int as
    "7"^^xsd:integer): the on-disk store holds that form, the mirror the same, and a removal written as the file
    wrote the literal removes it."""
    disk = Store(directory=tmp_path, engine=engine, validate=False)
    try:
        disk.load(scene_id, data=TURTLE, format="turtle")
        held = disk.triples(scene_id)
        graph = str(scene_graph_iri(scene_id))
        assert disk.mirror.triples(graph) == held
        assert _forms(held)["decimal"] == {("1", XSD.decimal)}  # four lexical forms, one value: one term on disk
        for t in parse_rdf(data=TURTLE, format="turtle"):
            disk.remove(scene_id, [t])
            assert disk.mirror.triples(graph) == disk.triples(scene_id), t
        assert disk.triples(scene_id) == set()
    finally:
        disk.close()
