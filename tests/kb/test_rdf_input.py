"""RDF input from untrusted hands: JSON-LD reaches nothing outside the document and drops nothing silently;
N-Triples is read by a linear parser whose errors name the line; the store stays as it was on every refusal."""

import json

import pytest
from rdflib import BNode, Graph, Literal, URIRef
from rdflib.compare import to_isomorphic

from affordkb.kb.errors import LoadError
from affordkb.kb.namespace import AKB, scene_graph_iri
from affordkb.kb.rdf_input import MAX_JSON_DEPTH, jsonld_triples, parse_rdf
from affordkb.kb.store import canonical

CTX = {"akb": str(AKB), "xsd": "http://www.w3.org/2001/XMLSchema#"}
GOOD = "@prefix akb: <https://w3id.org/affordkb#> .\nakb:mug0 a akb:Mug .\n"


def remote_documents(where: str, secret_file: str) -> dict:
    url = f"http://{where}/context.jsonld"
    return {
        "top": {"@context": url, "@id": "akb:mug0", "@type": "akb:Mug"},
        "https": {"@context": f"https://{where}/c", "@id": "akb:mug0"},
        "in_array": {"@context": [CTX, url], "@id": "akb:mug0", "@type": "akb:Mug"},
        "nested_node": {"@context": CTX, "@id": "akb:mug0", "akb:hasPart": {"@context": url, "@id": "akb:mug0_h"}},
        "in_graph": {"@context": CTX, "@graph": [{"@context": [url], "@id": "akb:mug0"}]},
        "import": {"@context": {"@import": url, **CTX}, "@id": "akb:mug0"},
        "scoped_term": {"@context": {**CTX, "part": {"@id": "akb:hasPart", "@context": url}},
                        "@id": "akb:mug0", "part": {"@id": "akb:mug0_h"}},
        "relative": {"@context": "context.jsonld", "@id": "akb:mug0"},
        "file": {"@context": f"file://{secret_file}", "@id": "akb:mug0"},
    }


@pytest.mark.parametrize("case", sorted(remote_documents("h", "/f")))
def test_non_inline_context_is_refused_without_any_fetch(listener, tmp_path, case):
    where, seen = listener
    secret = tmp_path / "secret.jsonld"
    secret.write_text('{"@context": {"akb": "https://w3id.org/affordkb#"}, "marker": "s3cret-f1le-c0ntent"}')
    doc = remote_documents(where, str(secret))[case]
    with pytest.raises(LoadError) as e:
        parse_rdf(data=json.dumps(doc), format="json-ld")
    assert "@context" in str(e.value) or "@import" in str(e.value)
    assert "s3cret" not in str(e.value)
    # Past the check too, rdflib's loader stays closed while affordkb parses.
    with pytest.raises(LoadError, match="loads no remote or file contexts"):
        jsonld_triples(doc)
    assert seen == []


def test_a_jsonld_file_with_a_remote_context_is_refused(listener, tmp_path):
    where, seen = listener
    f = tmp_path / "scene.jsonld"
    f.write_text(json.dumps({"@context": f"http://{where}/c", "@id": "akb:mug0"}))
    with pytest.raises(LoadError, match=f"http://{where}/c"):
        parse_rdf(path=f)
    assert seen == []


def test_inline_contexts_still_work():
    doc = {"@context": [CTX, {"Mug": "akb:Mug", "mass": {"@id": "akb:mass", "@type": "xsd:double"}}],
           "@graph": [{"@id": "akb:mug0", "@type": "Mug", "mass": "0.3",
                       "akb:hasPart": {"@context": {"h": "akb:Handle"}, "@id": "akb:mug0_h", "@type": "h"}}]}
    got = set(parse_rdf(data=json.dumps(doc), format="json-ld"))
    xsd_double = URIRef(CTX["xsd"] + "double")
    assert (AKB.mug0, AKB.mass, Literal("0.3", datatype=xsd_double)) in got and len(got) == 4


DROPPED = {
    "id_with_space": ({"@context": CTX, "@id": "akb:mug 0", "@type": "akb:Mug"}, "'akb:mug 0'"),
    "relative_id": ({"@context": {"@vocab": str(AKB)}, "@id": "mug0", "@type": "Mug"}, "'mug0'"),
    "object_with_space": ({"@context": CTX, "@id": "akb:mug0", "akb:hasPart": {"@id": "akb:a handle"}},
                          "'akb:a handle'"),
    "undefined_key": ({"@context": CTX, "@id": "akb:mug0", "colour": "red"}, "'colour'"),
    "language_with_space": ({"@context": CTX, "@id": "akb:mug0", "akb:label": {"@value": "x", "@language": "e n"}},
                            "language tag"),
    "bare_value_in_graph": ({"@context": CTX, "@graph": ["akb:mug0"]}, '"akb:mug0"'),
}


@pytest.mark.parametrize("case", sorted(DROPPED))
def test_what_rdflib_would_drop_is_an_error_naming_it(case):
    doc, named = DROPPED[case]
    with pytest.raises(LoadError) as e:
        parse_rdf(data=json.dumps(doc), format="json-ld")
    assert named in str(e.value) and "would be lost" in str(e.value)


def test_a_named_graph_is_refused_naming_it():
    doc = {"@context": CTX, "@id": "akb:elsewhere", "@graph": [{"@id": "akb:mug0", "@type": "akb:Mug"}]}
    with pytest.raises(LoadError, match="named graph https://w3id.org/affordkb#elsewhere holds 1 triple"):
        parse_rdf(data=json.dumps(doc), format="json-ld")


def test_deliberate_nulls_are_not_drops():
    doc = {"@context": {**CTX, "ignored": None}, "@id": "akb:mug0", "@type": "akb:Mug", "ignored": 1,
           "akb:mass": None, "akb:label": {"@value": None}}
    assert parse_rdf(data=json.dumps(doc), format="json-ld") == [(AKB.mug0, URIRef(
        "http://www.w3.org/1999/02/22-rdf-syntax-ns#type"), AKB.Mug)]


@pytest.mark.parametrize("depth", [MAX_JSON_DEPTH + 1, 3000])
def test_deep_jsonld_is_refused_naming_the_nesting(depth):
    head = '{"@context": {"akb": "https://w3id.org/affordkb#"}, "@id": "akb:m", "akb:p": '
    text = head + "[" * depth + "]" * depth + "}"
    with pytest.raises(LoadError, match="nested too deeply"):
        parse_rdf(data=text, format="json-ld")


def test_deep_turtle_is_a_load_error():
    depth = 3000
    text = "@prefix akb: <https://w3id.org/affordkb#> .\nakb:x akb:p " + "[ akb:p " * depth + "1" + " ]" * depth + " ."
    with pytest.raises(LoadError, match="nested too deeply"):
        parse_rdf(data=text, format="turtle")


@pytest.mark.parametrize("constant", ["Infinity", "-Infinity", "NaN"])
def test_jsonld_refuses_non_json_numbers(constant):
    with pytest.raises(LoadError, match=f"{constant} is not JSON"):
        parse_rdf(data='{"@id": "https://w3id.org/affordkb#m", "https://w3id.org/affordkb#mass": ' + constant + "}",
                  format="json-ld")


# ---------------------------------------------------------------------- N-Triples
NT = """<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "x" .
<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "x"^^<http://www.w3.org/2001/XMLSchema#string> .
<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "y"@en .
<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "1.5"^^<http://www.w3.org/2001/XMLSchema#double> .
<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "a\\nb\\"c\\u00e9\\U0001F600" .
# a comment
_:b1 <https://w3id.org/affordkb#p> _:b2 .
_:b2 <https://w3id.org/affordkb#p> _:b1 .
"""


def _graph(triples) -> Graph:
    g = Graph()
    for t in triples:
        g.add(canonical(t))
    return g


def test_ntriples_terms_are_rdflibs():
    ours = parse_rdf(data=NT, format="nt")
    assert to_isomorphic(_graph(ours)) == to_isomorphic(_graph(Graph().parse(data=NT, format="nt")))
    assert all(type(t) in (URIRef, BNode, Literal) for triple in ours for t in triple)


def test_ntriples_blank_nodes_are_new_per_document():
    text = "_:b1 <https://w3id.org/affordkb#p> _:b1 .\n"
    (s1, _, o1), = parse_rdf(data=text, format="nt")
    (s2, _, _), = parse_rdf(data=text, format="nt")
    assert s1 == o1 and s1 != s2


def test_a_long_ntriples_literal_is_read_whole():
    big = "x" * 2_000_000
    (_, _, o), = parse_rdf(data=f'<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "{big}" .\n', format="nt")
    assert str(o) == big


@pytest.mark.parametrize("text, line", [
    ('<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "x" .\n<https://w3id.org/affordkb#s> <p> "y" .\n',
     2),
    ('\n\n<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "unterminated .\n', 3),
    ('<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> <https://w3id.org/affordkb#a b> .\n', 1),
])
def test_ntriples_errors_name_the_line(text, line):
    with pytest.raises(LoadError, match=f"^<data>:{line}: N-Triples syntax error"):
        parse_rdf(data=text, format="nt")


def test_ntriples_file_errors_name_file_and_line(tmp_path):
    f = tmp_path / "bad.nt"
    f.write_text('<https://w3id.org/affordkb#s> <https://w3id.org/affordkb#p> "x" .\nnot a triple\n')
    with pytest.raises(LoadError, match=f"^{f}:2: "):
        parse_rdf(path=f)


def test_ntriples_refuses_what_rdf_1_1_has_not():
    s, p = "<https://w3id.org/affordkb#s>", "<https://w3id.org/affordkb#p>"
    with pytest.raises(LoadError, match="triple terms"):
        parse_rdf(data=f"{s} {p} <<( {s} {p} {s} )>> .\n", format="nt")
    with pytest.raises(LoadError, match="directional"):
        parse_rdf(data=f'{s} {p} "x"@en--ltr .\n', format="nt")
    with pytest.raises(LoadError, match="surrogates"):
        parse_rdf(data=f'{s} {p} "x\ud800" .\n', format="nt")


# ---------------------------------------------------------------------- the store stays as it was
@pytest.mark.parametrize("fmt, text", [
    ("json-ld", json.dumps({"@context": "http://127.0.0.1:9/c", "@id": "akb:mug0"})),
    ("json-ld", json.dumps({"@context": CTX, "@id": "akb:mug 1", "@type": "akb:Mug"})),
    ("nt", '<https://w3id.org/affordkb#mug1> <http://www.w3.org/1999/02/22-rdf-syntax-ns#type> "x .\n'),
])
def test_refused_input_leaves_the_store_as_it_was(store, scene_id, fmt, text):
    store.load(scene_id, data=GOOD, format="turtle")
    before = store.triples(scene_id), store.mirror.triples(str(scene_graph_iri(scene_id)))
    with pytest.raises(LoadError):
        store.load(scene_id, data=text, format=fmt)
    assert (store.triples(scene_id), store.mirror.triples(str(scene_graph_iri(scene_id)))) == before


def test_turtle_text_with_a_relative_iri_is_refused_by_name():
    with pytest.raises(LoadError, match=r"relative IRI <mug0> has no base"):
        parse_rdf(data="<mug0> a <https://w3id.org/affordkb#Mug> .", format="turtle")


def test_turtle_text_with_its_own_base_resolves_against_it():
    triples = parse_rdf(data="@base <https://example.org/lab/> . <mug0> a <Mug> .", format="turtle")
    assert [str(t) for t in triples[0]] == ["https://example.org/lab/mug0",
                                            "http://www.w3.org/1999/02/22-rdf-syntax-ns#type",
                                            "https://example.org/lab/Mug"]
