"""`affordkb run --holding-force`: each pick's least holding force in the row, measured without changing the trial,
keyed apart from unmeasured rows, and tabled in the report."""

from __future__ import annotations

import importlib.util

import pytest

from affordkb.tasks.report import holding_table
from affordkb.tasks.runner import Trial, latest_rows, recorded, row_key

needs_sim = pytest.mark.skipif(importlib.util.find_spec("robosuite") is None,
                               reason="needs the sim extra (robosuite, mujoco)")


@pytest.mark.slow
@needs_sim
def test_a_measured_trial_records_the_least_force_and_goes_on_as_an_unmeasured_one():
    from affordkb.sim.params import default_params
    from affordkb.tasks.executor import WorkerContext, run_trial

    ctx = WorkerContext()
    plain = run_trial(Trial("place_in_container", "geometry", 0, 11, perception="perceived"), ctx)
    measured = run_trial(Trial("place_in_container", "geometry", 0, 11, perception="perceived",
                               measure_holding=True), ctx)
    assert not measured.get("error"), measured["reason"]  # the guard was on: the judge read outside it
    assert plain["holding_force"] is None and measured["measure_holding"]
    assert measured["pick"], measured["reason"]  # a plain pick in an open container task: a pick to measure
    (h,) = measured["holding_force"]
    assert h["object"] and h["commanded"] == pytest.approx(measured["commanded_force"][0], abs=0.005)
    assert h["probes"] >= 2
    high = default_params().holding.high
    if h["held_at_commanded"]:
        assert 0.5 <= h["least"] <= h["commanded"]
    else:  # searched above the commanded force, up to the hand's peak
        assert h["least"] is None or h["commanded"] < h["least"] <= high
    for k in ("success", "pick", "place", "steps", "slip_mm", "displaced", "grip_force", "reason"):
        assert measured[k] == plain[k], k
    assert row_key(plain) != row_key(measured)


def _row(method: str, trial: int, least: float | None, obj: str = "mug_1", **held) -> dict:
    return {"task": "pick_from_clutter", "method": method, "trial": trial, "seed": trial, "perception": "perceived",
            "measure_holding": True, "holding_force": [{"object": obj, "part": "body", "least": least,
                                                        "commanded": 40.0, "tolerance": 0.5, "probes": 8, **held}]}


def test_the_force_table_compares_each_method_with_geometry_on_the_same_trials():
    rows = [_row("geometry", 0, 4.0), _row("geometry", 1, 6.0), _row("full", 0, 2.0), _row("full", 1, 3.0),
            _row("full", 2, None),  # a row from before the search above the commanded force: no flag
            _row("full", 3, 50.0, held_at_commanded=False)]  # held only above the commanded 40 N
    table = holding_table(rows)
    full = next(line for line in table.splitlines() if line.startswith("| Ours (full) | **all**"))
    cells = [c.strip() for c in full.strip("|").split("|")]
    assert cells[2:9] == ["4", "2", "1", "18.3", "3.0", "40.6", "40"]
    assert cells[9] == "0.46"  # the mean of 2/40, 3/40 and 50/40
    assert cells[10] == "-50 % (2)"  # 2.5 against 5.0 on trials 0 and 1, the only trials geometry has
    assert holding_table([{k: v for k, v in r.items() if k != "holding_force"} for r in rows]) is None
    assert "condim" in table.splitlines()[0]


def test_a_measured_row_is_not_replaced_by_an_unmeasured_one_of_the_same_trial():
    measured = {**_row("full", 0, 2.0), "contact": "c1"}
    plain = {**measured, "measure_holding": False, "holding_force": None}
    assert latest_rows([measured, plain]) == [measured]  # a plain run after a measured one into the same OUT
    assert latest_rows([plain, measured]) == [measured]
    other = {**plain, "contact": "c2"}  # other contact settings: another experiment, the newer row counts
    assert latest_rows([measured, other]) == [other]


def test_a_measured_row_answers_its_unmeasured_trial_unless_it_failed():
    measured = {**_row("full", 0, 2.0), "contact": "c1"}
    plain_key = (*row_key(measured)[:6], False, "c1")
    assert recorded([measured])[plain_key] is measured  # a plain run into this OUT runs nothing again
    broken = {**measured, "error": "RuntimeError: the probe fell over"}
    assert plain_key not in recorded([broken])
    plain = {**broken, "measure_holding": False, "holding_force": None, "error": None}
    assert latest_rows([broken, plain]) == [plain]  # the plain run that worked is the trial's row
