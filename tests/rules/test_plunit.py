"""Every plunit unit beside the rules, and one load of every rule file and every Turtle file, warning-free."""

import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
UNITS = sorted((ROOT / "rules").glob("*.plt"))
RULES = sorted((ROOT / "rules").glob("*.pl")) + [ROOT / "src" / "affordkb" / "kb" / "bridge.pl"]
TURTLE = sorted(ROOT.glob("ontology/*.ttl")) + sorted(ROOT.glob("kb/*.ttl")) + sorted(ROOT.glob("examples/*.ttl"))


def swipl(*goals: str) -> subprocess.CompletedProcess:
    args = ["swipl", "-q", "--on-warning=status", "--on-error=status"]
    for g in goals:
        args += ["-g", g]
    return subprocess.run(args + ["-t", "halt"], cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_every_rule_module_has_a_unit():
    modules = {p.stem for p in (ROOT / "rules").glob("*.pl")} - {"load", "fixture"}
    assert modules <= {p.stem for p in UNITS}


@pytest.mark.parametrize("unit", UNITS, ids=lambda p: p.name)
def test_plunit(unit):
    r = swipl(f"consult('rules/load.pl'), consult('{unit.relative_to(ROOT)}')", "run_tests")
    assert r.returncode == 0, r.stdout + r.stderr


@pytest.mark.parametrize("rule_file", RULES, ids=lambda p: p.name)
def test_rule_file_loads_without_warning(rule_file):
    r = swipl(f"consult('{rule_file.relative_to(ROOT)}')")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Warning" not in r.stderr, r.stderr


@pytest.mark.parametrize("ttl", TURTLE, ids=lambda p: p.name)
def test_turtle_loads_in_prolog(ttl):
    goal = (f"use_module(library(semweb/rdf_db)), use_module(library(semweb/turtle)), "
            f"rdf_load('{ttl.relative_to(ROOT)}', [graph(g), format(turtle), silent(true)]), "
            f"rdf_graph_property(g, triples(N)), N > 0")
    r = swipl(goal)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "Warning" not in r.stderr, r.stderr


@pytest.mark.parametrize("ttl", TURTLE, ids=lambda p: p.name)
def test_turtle_parses_in_rdflib(ttl):
    import rdflib

    assert len(rdflib.Graph().parse(ttl, format="turtle")) > 0


def test_kb_terms_are_declared():
    """Every akb: term the knowledge uses is declared in the ontology (no typo goes unseen)."""
    import rdflib
    from rdflib import RDF

    from affordkb.kb.namespace import AKB
    from affordkb.kb.validation import Validator

    onto = rdflib.Graph().parse(ROOT / "ontology" / "affordkb.ttl")
    kb = rdflib.Graph()
    for f in ("objects", "tasks", "params"):
        kb.parse(ROOT / "kb" / f"{f}.ttl")
    v = Validator(rdflib.Graph(), onto)
    problems = v.check_vocabulary(kb)
    declared = set(onto.subjects())
    undeclared = {str(o) for _s, p, o in kb if p != RDF.type and isinstance(o, rdflib.URIRef)
                  and str(o).startswith(str(AKB)) and o not in declared}
    assert not problems, problems
    assert not undeclared, undeclared
