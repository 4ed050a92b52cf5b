"""One list of methods, kb/methods.json: the rules, the grasp planner and the task runs read the same names."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

from affordkb.grasp import planner
from affordkb.kb.explain import show
from affordkb.tasks import report, runner
from affordkb.tasks.methods import ABLATIONS, METHODS, REGISTRY, load_methods, resolve_methods

ROOT = Path(__file__).resolve().parents[2]
RECORDED = sorted((ROOT / "docs" / "results").glob("*trials.jsonl.gz"))


def test_prolog_and_python_know_the_same_methods(engine):
    rows = engine.query("method(M, C)").rows
    prolog = {r["M"]: show(r["C"]) for r in rows}
    assert tuple(prolog) == planner.METHODS  # the planner's list is method/2's, in the registry's order
    assert {m.planner for m in METHODS.values()} == set(prolog)
    criteria = {e["name"]: e["criteria"] for e in json.loads(REGISTRY.read_text())["methods"] if "criteria" in e}
    for name, c in criteria.items():
        expect = [f"score({c['score']})", f"collision({c['collision']})"] + (["knowledge"] if c["knowledge"] else [])
        assert prolog[name] == "[" + ", ".join(expect) + "]", name


def test_the_names_users_type():
    assert list(METHODS) == ["geometry", "collision", "com", "full", "full-no-monitor", "full-no-com",
                             "full-no-rules"]
    assert ABLATIONS == {"monitor": "full-no-monitor", "com": "full-no-com", "rules": "full-no-rules"}
    assert METHODS["full-no-monitor"].planner == "full" and METHODS["full-no-monitor"].monitor is False
    assert METHODS["full-no-com"].planner == "full-no-com" and METHODS["full-no-com"].monitor is True
    assert [m.name for m in resolve_methods(["full"], ["com,rules"])] == ["full", "full-no-com", "full-no-rules"]


def test_a_method_planning_as_an_unknown_one_is_refused(tmp_path):
    bad = tmp_path / "methods.json"
    bad.write_text(json.dumps({"methods": [{"name": "x", "title": "X", "monitor": True, "planner": "nope"}]}))
    with pytest.raises(ValueError, match="'x' plans as 'nope'"):
        load_methods(bad)


@pytest.mark.skipif(not RECORDED, reason="no recorded trial rows in docs/results")
@pytest.mark.parametrize("recorded", RECORDED, ids=lambda p: p.name)
def test_recorded_runs_report_and_resume_only_under_their_own_settings(recorded, tmp_path):
    """Recorded rows make a report. A run started now takes a recorded row as done only when the row says which
    perception mode and contact settings made it and those are today's: rows from before they were recorded (oracle
    runs under settings nobody wrote down) or under other settings would mix two experiments in one table."""
    with gzip.open(recorded, "rt") as f:
        rows = [json.loads(line) for line in f if line.strip()]
    names = {r["method"] for r in rows}
    assert names <= set(METHODS), names - set(METHODS)
    (tmp_path / runner.RESULTS).write_text("".join(json.dumps(r) + "\n" for r in rows))
    done = runner.recorded(runner.load_results(tmp_path))
    for first in (rows[0], rows[-1]):
        run_seed = next(s for s in range(1000) if runner.trial_seed(s, first["task"], first["trial"]) == first["seed"])
        trials = runner.plan_trials([first["task"]], resolve_methods([first["method"]]), first["trial"] + 1,
                                    run_seed, tuple(first.get("disturb", ())), perception=("perceived", "oracle"))
        mine = [t for t in trials if (t.trial, t.method) == (first["trial"], first["method"])]
        # The modes recorded for this trial under today's settings, and only those, are taken as done.
        current = {r["perception"] for r in rows if "perception" in r and r.get("contact") == runner.contact_settings()
                   and (r["task"], r["method"], r["trial"], r["seed"], tuple(r.get("disturb", ())))
                   == (first["task"], first["method"], first["trial"], first["seed"], tuple(first.get("disturb", ())))}
        assert {t.perception for t in mine if t.key in done} == current
    text = report.markdown(rows)
    assert all(METHODS[m].title in text for m in names)
    assert all(f"perception: {m}" in text or f"## Perception: {m}" in text
               for m in {r.get("perception", "oracle") for r in rows})


@pytest.mark.slow
def test_the_planner_plans_by_every_method_name(engine):
    """The names reach Prolog quoted: full-no-com is one atom, not full - no - com."""
    pytest.importorskip("robosuite")
    pytest.importorskip("fcl")
    from affordkb.pipeline import Pipeline

    p = Pipeline("bottle", engine=engine, encoder="lexical")
    p.reset()
    p.perceive()
    _plan, target, checker = p.plan("pick_and_place", "bottle0", "full")
    cands = p.planner.candidates(target, checker)
    plans = {m: p.planner.plan("bottle", "pick_and_place", target, checker, m, candidates=cands, explain=False)
             for m in planner.METHODS}
    ids = {m: {c.id for c in pl.ranked} for m, pl in plans.items()}
    assert all(pl.method == m for m, pl in plans.items())
    assert ids["full"] and ids["full-no-com"] == ids["full"]  # the same checks, another order
    assert ids["full-no-rules"] == ids["collision"]  # path-checked, the knowledge not asked
    with pytest.raises(ValueError, match="unknown method 'full_no_com'.*full-no-com"):
        p.planner.plan("bottle", "pick_and_place", target, checker, "full_no_com", candidates=cands)
