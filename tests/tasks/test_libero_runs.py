"""`affordkb run` on LIBERO's tasks: each trial ends in LIBERO's own success check, whose verdict the row records."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

CLI = [sys.executable, "-m", "affordkb.cli"]
ENV = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _run(*args, timeout=900):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout, env=ENV)


@pytest.mark.slow
def test_a_task_of_each_suite_runs_to_libero_s_check(tmp_path):
    tasks = "libero_spatial:0,libero_object:1,libero_goal:3"  # goal:3 opens a drawer and puts the bowl in it
    r = _run("run", tasks, "--trials", "1", "--method", "full", "--workers", "1", "--quiet", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr[-3000:]
    rows = [json.loads(line) for line in (tmp_path / "trials.jsonl").read_text().splitlines()]
    assert sorted(row["task"] for row in rows) == sorted(tasks.split(","))
    limits = {"libero_spatial": 220, "libero_object": 280, "libero_goal": 300}
    for row in rows:
        assert row["libero"] and row["check_ran"], row
        assert isinstance(row["success"], bool) and row["reason"], row
        assert row["max_steps"] == limits[row["suite"]] and 0 <= row["steps"] <= row["max_steps"], row
        assert row["perception"] == "perceived" and row["log"][0].startswith("init state 0 of 50"), row
        if row["task"] == "libero_goal:3":  # the drawer is opened first, though the goal says only In
            assert row["log"][1].startswith("open wooden_cabinet_1_top_region"), row["log"]
        if row["success"]:
            assert row["reason"] == "ok" and row["succeeded_at"] is not None and row["pick"] and row["place"]


def test_a_bad_bddl_file_names_its_line_and_runs_nothing(tmp_path):
    bad = tmp_path / "bad.bddl"
    bad.write_text("(define (problem LIBERO_Tabletop_Manipulation)\n  (:domain robosuite)\n"
                   "  (:objects plate_1 - plate\n")
    out = tmp_path / "out"
    r = _run("run", str(bad), "--trials", "1", "--out", str(out))
    assert r.returncode == 2, r.stderr[-2000:]
    assert f"{bad}:1:" in r.stderr, r.stderr[-2000:]
    assert not (out / "trials.jsonl").exists()


def test_the_list_names_libero_s_suites_and_their_tasks():
    r = _run("run", "--list", timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "LIBERO libero_spatial (10 tasks, 220 steps each):" in r.stdout
    assert "libero_10:0" in r.stdout and "LIVING_ROOM_SCENE2_put_both_the_alphabet_soup" in r.stdout
    assert "LIBERO libero_90 (90 tasks, 400 steps each):" in r.stdout


def test_an_unknown_suite_index_is_a_user_error(tmp_path):
    r = _run("run", "libero_goal:10", "--out", str(tmp_path), timeout=300)
    assert r.returncode == 2 and "libero_goal has tasks 0 to 9" in r.stderr, r.stderr[-2000:]


def test_a_libero_task_is_named_by_its_name_or_its_suite_and_index():
    from affordkb.tasks.command import resolve_any

    name = "pick_up_the_black_bowl_between_the_plate_and_the_ramekin_and_place_it_on_the_plate"
    assert resolve_any([name]) == ["libero_spatial:0"]
    assert resolve_any(["libero_spatial:0,pick_from_clutter", "libero_goal:9"]) == [
        "libero_spatial:0", "pick_from_clutter", "libero_goal:9"]
    with pytest.raises(KeyError, match="nor is it a LIBERO task"):
        resolve_any(["pick_up_the_teapot"])
