"""Rates, intervals and reports from trial rows (rows written here by hand: the arithmetic is under test)."""

from __future__ import annotations

import json

import pytest

from affordkb.tasks import report, runner
from affordkb.tasks.methods import METHODS, resolve_methods
from affordkb.tasks.metrics import overall, summarize, wilson
from affordkb.tasks.suite import SUITE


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


def _textbook_wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The formula wilson() was written as before it called scipy (Wilson 1927, no continuity correction)."""
    import math

    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (100 * max(0.0, c - h), 100 * min(1.0, c + h))


def test_scipys_wilson_interval_is_the_textbook_formulas():
    for n in [1, 2, 3, 5, 10, 20, 37, 50, 100, 400]:
        for k in sorted({0, 1, n // 3, n // 2, n - 1, n}):
            got, want = wilson(k, n), _textbook_wilson(k, n)
            assert got == pytest.approx(want, abs=1e-3), (k, n)
    assert wilson(7, 20, z=2.576) == pytest.approx(_textbook_wilson(7, 20, z=2.576), abs=1e-3)  # 99%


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


def test_the_libero_table_stands_our_suites_beside_the_published_policies():
    rows = [row(f"libero_object:{i}", "full", 0, i < 3, libero=True, suite="libero_object") for i in range(4)]
    rows += [row("libero_10:1", m, t, t == 0, libero=True, suite="libero_10") for m in ("geometry", "full")
             for t in range(2)]
    text = report.markdown(rows)
    assert "| libero_object | Ours (full) | 4 | 4 | 75 (30-95) | 88.4 | 98.4 |" in text
    assert "| libero_10 | Geometry-only | 1 | 2 | 50 (9-91) | 53.7 | 94.5 |" in text
    assert "| libero_10:1 (LIVING_ROOM_SCENE2: the cream cheese box and the butter in the basket) | 50 (2) | 50 (2) |" \
        in text
    assert report.libero_table([row("pick_from_clutter", "full", 0, True)]) is None


def test_the_plots_draw_each_rate_with_its_wilson_interval(tmp_path, monkeypatch):
    from matplotlib.axes import Axes

    drawn = []
    bar = Axes.bar

    def recording_bar(self, x, height, *args, **kw):
        drawn.append((list(height), kw.get("yerr")))
        return bar(self, x, height, *args, **kw)

    monkeypatch.setattr(Axes, "bar", recording_bar)
    rows = [row("pick_from_clutter", "full", i, i < 3, collision=i == 0) for i in range(4)]
    rows += [row("cut_avoid_blade_grasp", "geometry", i, i < 1) for i in range(5)]
    report.plots(rows, tmp_path)
    clutter, suite_geometry, suite_full = drawn
    assert clutter[0] == [75.0, 25.0, 75.0]  # success, collision, stability of 4 trials
    for rate, k, below, above in zip(clutter[0], (3, 1, 3), *clutter[1]):
        lo, hi = wilson(k, 4)
        assert (rate - below, rate + above) == pytest.approx((lo, hi))
    shown = [t.slug for t in SUITE.values() if t.slug in ("cut_avoid_blade_grasp", "pick_from_clutter")]
    cut, clutter_task = shown.index("cut_avoid_blade_grasp"), shown.index("pick_from_clutter")
    assert suite_geometry[0][cut] == 20.0
    assert (20.0 - suite_geometry[1][0][cut], 20.0 + suite_geometry[1][1][cut]) == pytest.approx(wilson(1, 5))
    assert suite_geometry[0][clutter_task] == 0 and suite_geometry[1][0][clutter_task] == 0.0  # no trials, no bar
    assert suite_geometry[1][1][clutter_task] == 0.0
    assert (75.0 - suite_full[1][0][clutter_task], 75.0 + suite_full[1][1][clutter_task]) == pytest.approx(
        wilson(3, 4))


def test_the_report_names_the_code_that_made_its_rows_and_says_when_they_mix():
    one = [row("pick_from_clutter", "full", i, True, code="abc1234") for i in range(2)]
    assert "code abc1234," in report.markdown(one) and "code versions" not in report.markdown(one)
    mixed = one + [row("pick_from_clutter", "full", 2, True, code="def5678"), row("pick_from_clutter", "full", 3, True)]
    text = report.markdown(mixed)
    assert "code abc1234, def5678, unrecorded, params unrecorded" in text
    assert "(3 code versions: the rows are not one experiment)" in text
    data = [row("pick_from_clutter", "full", i, True, code="abc1234", params=p) for i, p in enumerate(("a", "b"))]
    assert "params a, b" in report.markdown(data) and "(2 params versions:" in report.markdown(data)


def test_the_code_version_is_this_checkouts_commit():
    import subprocess
    from pathlib import Path

    import affordkb

    head = subprocess.run(["git", "-C", str(Path(affordkb.__file__).parent), "rev-parse", "--short=7", "HEAD"],
                          capture_output=True, text=True)
    if head.returncode != 0:
        pytest.skip("not a git checkout: the version is the package's")
    assert runner.code_version().startswith(head.stdout.strip()[:7])


def test_plots_never_mix_perception_modes(tmp_path):
    rows = [row("pick_from_clutter", m, i, i % 2 == 0, perception=mode)
            for m in ("geometry", "full") for i in range(4) for mode in ("perceived", "oracle")]
    names = {f.name for f in report.plots(rows, tmp_path)}
    assert names == {"table3.png", "table4.png", "table3-oracle.png", "table4-oracle.png"}
    (tmp_path / "one").mkdir()
    assert {f.name for f in report.plots(rows[:1], tmp_path / "one")} == {"table3.png", "table4.png"}
