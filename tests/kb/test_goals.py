"""Goals from Python values: the text is Prolog's quoting, and Prolog reads back the value that went in."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rdflib import Literal, URIRef

from affordkb.kb.goals import Var, atom, conj, goal, term
from affordkb.kb.terms import Term

POURING = "https://w3id.org/affordkb#PouringTask"


def test_the_brief_example():
    assert goal("grasp_part", POURING, "mug0", Var("P")) == f"grasp_part('{POURING}', 'mug0', P)"


@pytest.mark.parametrize("text, quoted", [
    ("mug0", "'mug0'"),
    ("Mug0", "'Mug0'"),  # unquoted it would be a variable
    ("_", "'_'"),
    ("", "''"),
    ("it's", "'it\\'s'"),
    ("back\\slash", "'back\\\\slash'"),
    ("\\'", "'\\\\\\''"),  # a backslash, then a quote: each escaped on its own
    ("a\nb\tc\rd", "'a\\nb\\tc\\rd'"),
    ("bell\x07", "'bell\\x7\\'"),
    ("tasse à café 日本", "'tasse à café 日本'"),  # any other character as it is (the engine sends UTF-8)
    ("full-no-com", "'full-no-com'"),  # one atom, not full - no - com
    ("[]", "'[]'"),  # the atom, not the empty list
    (POURING, f"'{POURING}'"),
])
def test_atoms_are_quoted_by_prologs_rules(text, quoted):
    assert atom(text) == quoted == term(text)


def test_an_iri_is_an_atom_of_its_text():
    assert term(URIRef(POURING)) == f"'{POURING}'"


@pytest.mark.parametrize("value, text", [
    (0, "0"), (7, "7"), (-3, "-3"), (10**30, "1" + "0" * 30), (np.int64(-4), "-4"),
    (0.25, "0.25"), (-0.5, "-0.5"), (1e-05, "1e-05"), (1e16, "1e+16"), (np.float64(0.1), "0.1"),
    (math.inf, "1.0Inf"), (-math.inf, "-1.0Inf"), (math.nan, "1.5NaN"),
    (True, "true"), (False, "false"),
])
def test_numbers_are_numbers(value, text):
    assert term(value) == text


def test_lists_variables_and_compound_terms():
    assert term([]) == "[]"
    assert term(["a", 1, [Var("X"), -2.5]]) == "['a', 1, [X, -2.5]]"
    assert term(("a", "b")) == "['a', 'b']"
    assert term(Term("risk", (Var("T"), Var("R"), Var("Th")))) == "risk(T, R, Th)"
    assert goal("explain", Term("chosen_grasp", ("plan1", "full", POURING, Var("_"))), Var("P")) == \
        f"explain(chosen_grasp('plan1', 'full', '{POURING}', _), P)"
    assert goal("load_kb") == "load_kb"
    assert goal("=", Var("X"), 1) == "'='(X, 1)"  # a functor that is no plain name is quoted too
    assert conj(goal("instance_of", Var("O"), POURING), goal("object", Var("O"))) == \
        f"instance_of(O, '{POURING}'), object(O)"


@pytest.mark.parametrize("name", ["p", "x1", "1X", "", "P-1", "P Q", "Ä"])
def test_a_variable_needs_a_variable_name(name):
    with pytest.raises(ValueError, match="not a Prolog variable name"):
        Var(name)


def test_values_without_a_prolog_form_are_refused():
    with pytest.raises(TypeError, match="no Prolog term for a dict"):
        term({"a": 1})
    with pytest.raises(TypeError, match="no Prolog term for a NoneType"):
        term(None)
    with pytest.raises(TypeError, match="a literal has no one Prolog form"):
        term(Literal(0.5))


ROUND_TRIP = ["mug0", "Mug0", "_", "", "it's", "back\\slash", "\\'", "a\nb\tc", "bell\x07", "tasse à café 日本",
              "full-no-com", "[]", POURING, "'quoted'", "a,b", "f(x)", "%", "/*", "."]


@pytest.mark.parametrize("value", ROUND_TRIP, ids=range(len(ROUND_TRIP)))
def test_prolog_reads_back_the_atom_that_went_in(engine, value):
    rows = engine.query(conj(goal("=", Var("X"), value), goal("atom", Var("X"))), limit=1).rows
    assert [str(r["X"]) for r in rows] == [value]  # an IRI's atom comes back as a URIRef


@pytest.mark.parametrize("value", [0, -3, 10**30, 0.25, -0.5, 1e-05, 1e16, 5e-324, -math.inf, [1, "a", [-2.5]]])
def test_prolog_reads_back_the_number_or_list_that_went_in(engine, value):
    assert engine.query(goal("=", Var("X"), value), limit=1).rows == [{"X": value}]


def test_a_quoted_name_reaches_the_rules_as_its_local_name(engine):
    """The rules take an object's local name or its IRI (DESIGN.md): quoted, both mean the mug."""
    from affordkb import paths
    from affordkb.kb.namespace import AKB
    from affordkb.kb.store import Store

    store = Store(engine=engine)
    store.load("goals_kitchen", path=paths.root() / "examples" / "kitchen.ttl", replace=True)
    try:
        for obj in ("mug0", str(AKB.mug0)):
            rows = engine.query(goal("grasp_part", "pouring", obj, Var("P")), scene="goals_kitchen").rows
            assert rows == [{"P": AKB.mug0_handle}]
    finally:
        store.drop("goals_kitchen")
