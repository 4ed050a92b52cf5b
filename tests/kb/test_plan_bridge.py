"""The planner's facts through bridge.pl: its term text read, checked and turned into choice.pl's facts."""

from __future__ import annotations

import pytest

from affordkb.kb.goals import Var, goal

MUG = "'https://w3id.org/affordkb#mug0'"
PARTS = "['https://w3id.org/affordkb#mug0_body','https://w3id.org/affordkb#mug0_handle']"


def _plan(cands: str, outward: str = "[]") -> str:
    return f"plan({MUG},{PARTS},[{cands}],{outward})"


@pytest.fixture
def plan(engine):
    yield "bridge_test_plan"
    engine.call_json("py_drop_plan", "bridge_test_plan")


def test_a_plan_is_read_and_ranked(engine, plan):
    out = engine.call_json("py_add_plan", plan, _plan("c(1,0,0.9,0.8,true,true,0,0,-1),"
                                                      "c(2,0,0.95,0.5,unchecked,unchecked,0,0,-1)"))
    assert out == {"ok": True, "added": 2, "removed": 0}
    ids = lambda name: engine.query(goal(name, plan, "geometry", "pouring", Var("I"))).rows[0]["I"]  # noqa: E731
    assert ids("prospects") == [2, 1] and ids("ranked") == [1]
    assert engine.call_json("py_check_plan", plan, "[f(2,true,false)]")["ok"]
    assert ids("ranked") == [2, 1]  # geometry trusts the grasp alone
    reasons = engine.call_json("py_plan_reasons", plan, "full", "pouring")["reasons"]
    assert sorted(reasons) == [["not_functional_part(akb:mug0_body)", [1, 2]]]
    assert engine.call_json("py_check_plan", plan, "[w(2)]")["ok"] and ids("ranked") == [1]


@pytest.mark.parametrize("text, names", [
    ("plan(x, [], [c(1,0,", "syntax"),
    (_plan("c(1,0,0.9,0.8,maybe,true,0,0,-1)"), "plan_candidate"),
    (_plan("c(1,5,0.9,0.8,true,true,0,0,-1)"), "part_index"),
    (_plan("c(1,0,0.9,X,true,true,0,0,-1)"), "ground_plan_term"),
    ("plan(1, [], [], [])", "plan(object,parts,candidates,outward)"),
])
def test_a_bad_plan_text_is_named_and_adds_nothing(engine, plan, text, names):
    assert engine.call_json("py_add_plan", plan, _plan("c(7,0,0.9,0.8,true,true,0,0,-1)"))["ok"]
    out = engine.call_json("py_add_plan", plan, text)
    assert out["ok"] is False and names in out["error"]["message"].replace(" ", "") + out["error"]["kind"]
    assert engine.query(goal("ranked", plan, "geometry", "pouring", Var("I"))).rows[0]["I"] == [7]  # as before


def test_a_bad_update_is_named(engine, plan):
    assert engine.call_json("py_add_plan", plan, _plan("c(1,0,0.9,0.8,unchecked,unchecked,0,0,-1)"))["ok"]
    out = engine.call_json("py_check_plan", plan, "[f(9,true,true)]")
    assert out["ok"] is False and "candidate" in out["error"]["message"]
