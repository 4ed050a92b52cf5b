"""Our compiled shapes agree with pyshacl, the reference SHACL implementation, on good and bad scenes."""

import pytest
from pyshacl import validate
from rdflib import Graph

from affordkb import paths
from affordkb.kb.store import Store, knowledge_graph

PREFIX = "@prefix akb: <https://w3id.org/affordkb#> .\n"
SCENES = {
    "good_mug": "akb:mug0 a akb:Mug ; akb:hasPart akb:h ; akb:mass 0.3e0 ; akb:confidence 0.9e0 . akb:h a akb:Handle .",
    "good_edge": "akb:a a akb:Cup . akb:b a akb:Bowl . akb:e a akb:CollisionRisk ; akb:source akb:a ; "
                 "akb:target akb:b ; akb:riskScore 0.4e0 ; akb:time 2.0e0 .",
    "good_vector": 'akb:a a akb:Box ; akb:position "0.1 -0.2 0.8"^^akb:Vector3 .',
    "bad_negative_risk": "akb:a a akb:Cup . akb:e a akb:CollisionRisk ; akb:source akb:a ; akb:target akb:a ; "
                         "akb:riskScore -0.1e0 .",
    "bad_string_risk": 'akb:a a akb:Cup . akb:e a akb:CollisionRisk ; akb:source akb:a ; akb:target akb:a ; '
                       'akb:riskScore "high" .',
    "bad_two_scores": "akb:a a akb:Cup . akb:e a akb:CollisionRisk ; akb:source akb:a ; akb:target akb:a ; "
                      "akb:riskScore 0.1e0, 0.2e0 .",
    "bad_source_not_object": "akb:e a akb:CollisionRisk ; akb:source akb:Graspable ; akb:target akb:Graspable ; "
                             "akb:riskScore 0.1e0 .",
    "bad_confidence": "akb:a a akb:Cup ; akb:confidence 1.2e0 .",
    "bad_untyped_object": "akb:a akb:mass 1.0e0 .",
    "bad_part": "akb:a a akb:Cup ; akb:hasPart akb:b . akb:b a akb:Cup .",
    "bad_mass_zero": "akb:a a akb:Cup ; akb:mass 0.0e0 .",
    "bad_vector": 'akb:a a akb:Box ; akb:position "0.1 0.8"^^akb:Vector3 .',
    "bad_affords": "akb:a a akb:Cup ; akb:affords akb:Mug .",
}


# SHACL's sh:datatype checks the lexical form only of the XSD types; ours also checks akb:Vector3 and
# akb:Pose ("x y z"), so on these scenes we are stricter than the reference, on purpose.
STRICTER = {"bad_vector"}


@pytest.fixture(scope="module")
def kb():
    return knowledge_graph()


@pytest.mark.parametrize("name", sorted(SCENES))
def test_agrees_with_pyshacl(name, kb):
    data = Graph().parse(data=PREFIX + SCENES[name], format="turtle")
    shapes = Graph().parse(paths.shapes_file(), format="turtle")
    # SHACL reads rdfs:subClassOf from the data graph itself (no entailment): give it the knowledge too.
    # RDFS entailment would make anything used with akb:affords an Affordance, and hide the error.
    reference, _graph, text = validate(data + kb, shacl_graph=shapes, inference="none", advanced=False)
    ours = Store(engine=None)
    try:
        ours.add("s", list(data))
        conforms = True
    except Exception:  # noqa: BLE001 - ValidationError is what we expect here
        conforms = False
    assert conforms == name.startswith("good")
    if name in STRICTER:
        assert reference and not conforms
    else:
        assert conforms == reference, text
