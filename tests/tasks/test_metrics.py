"""Rates, intervals and reports from trial rows (rows written here by hand: the arithmetic is under test)."""

from __future__ import annotations

import json

import pytest

from affordkb.tasks import report, runner
from affordkb.tasks.methods import METHODS, resolve_methods
from affordkb.tasks.metrics import overall, summarize, wilson


def row(task, method, trial, success, **kw):
    base = {"task": task, "method": method, "trial": trial, "seed": trial, "disturb": [], "success": success,
            "pick": kw.pop("pick", success), "place": kw.pop("place", success), "collision": False,
            "stable": success, "grip_force": 20.0 if success else None, "replans": 0, "reason": "ok" if success
            else "pick of mug0 failed: fingers closed without holding the object", "seconds": 2.0}
    base.update(kw)
    return base


def test_wilson_matches_the_textbook_interval():
    lo, hi = wilson(19, 20)
    assert lo == pytest.approx(76.4, abs=0.1) and hi == pytest.approx(99.1, abs=0.1)
    assert wilson(0, 20)[0] == 0.0 and wilson(20, 20)[1] == 100.0
    assert wilson(0, 0) == (0.0, 0.0)


def test_rates_per_task_and_method():
    rows = [row("cut", "full", i, i < 3) for i in range(4)] + [row("cut", "geometry", i, False, pick=True)
                                                               for i in range(4)]
    rows[0]["collision"] = True
    s = summarize(rows)
    assert s[("cut", "full")].success == 75.0 and s[("cut", "full")].collision == 25.0
    assert s[("cut", "geometry")].success == 0.0 and s[("cut", "geometry")].pick == 100.0
    assert s[("cut", "geometry")].grip_force is None  # no trial held the object long enough to count
    assert overall(rows, "full").n == 4


def test_methods_resolve_with_ablations_and_refuse_unknown_names():
    names = [m.name for m in resolve_methods(["geometry,full", "full"], ["monitor"])]
    assert names == ["geometry", "full", "full-no-monitor"]
    assert METHODS["full-no-monitor"].monitor is False and METHODS["full"].monitor is True
    with pytest.raises(ValueError, match="unknown method 'magic'.*geometry"):
        resolve_methods(["magic"])
    with pytest.raises(ValueError, match="unknown ablation 'vision'"):
        resolve_methods(["full"], ["vision"])


def test_trial_seeds_do_not_depend_on_the_method():
    trials = runner.plan_trials(["cut", "use_tool_functional_grasp"], resolve_methods(["geometry,full"]), 3, run_seed=7)
    by = {}
    for t in trials:
        by.setdefault((t.task, t.trial), set()).add(t.seed)
    assert all(len(v) == 1 for v in by.values())
    assert len({t.seed for t in trials}) == 6  # different tasks and trials get different states
    assert runner.trial_seed(7, "cut", 0) != runner.trial_seed(8, "cut", 0)


def test_results_file_drops_a_line_cut_short_by_a_kill(tmp_path):
    good = json.dumps(row("cut", "full", 0, True))
    (tmp_path / runner.RESULTS).write_text(good + "\n" + good[:40])
    rows = runner.load_results(tmp_path)
    assert len(rows) == 1
    assert (tmp_path / runner.RESULTS).read_text() == good + "\n"
    (tmp_path / runner.RESULTS).write_text("not json\n")
    with pytest.raises(ValueError, match=r"trials.jsonl:1: not a JSON line"):
        runner.load_results(tmp_path)


def test_report_puts_the_papers_numbers_beside_ours(tmp_path):
    rows = [row("pick_from_clutter", m, i, i % 2 == 0) for m in ("geometry", "full") for i in range(4)]
    text = report.markdown(rows, "affordkb run pick_from_clutter")
    assert "| Geometry-only | 4 | 50 [45] |" in text
    assert "| Ours (full) | 4 | 50 [95] |" in text
    files = report.write_report(rows, tmp_path)
    assert (tmp_path / "report.md").read_text().startswith("# affordkb task run")
    assert all(f.exists() and f.stat().st_size > 0 for f in files)
    assert {f.name for f in files} >= {"report.md", "table3.png", "table4.png"}


def test_the_report_names_the_code_that_made_its_rows_and_says_when_they_mix():
    one = [row("pick_from_clutter", "full", i, True, code="abc1234") for i in range(2)]
    assert "code abc1234," in report.markdown(one) and "code versions" not in report.markdown(one)
    mixed = one + [row("pick_from_clutter", "full", 2, True, code="def5678"), row("pick_from_clutter", "full", 3, True)]
    text = report.markdown(mixed)
    assert "code abc1234, def5678, unrecorded (3 code versions: the rows are not one experiment)" in text


def test_the_code_version_is_this_checkouts_commit():
    import subprocess
    from pathlib import Path

    import affordkb

    head = subprocess.run(["git", "-C", str(Path(affordkb.__file__).parent), "rev-parse", "--short=7", "HEAD"],
                          capture_output=True, text=True)
    if head.returncode != 0:
        pytest.skip("not a git checkout: the version is the package's")
    assert runner.code_version().startswith(head.stdout.strip()[:7])
