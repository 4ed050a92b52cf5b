"""`affordkb run` end to end: real trials in the simulator, the JSON-lines log, resume after kill -9, reports."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from affordkb.tasks import runner
from affordkb.tasks.runner import RESULTS, row_key

pytestmark = pytest.mark.slow

THREE = ["cut_avoid_blade_grasp", "use_tool_functional_grasp", "place_in_container"]


def affordkb(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), HF_HUB_OFFLINE="1")
    return subprocess.Popen([sys.executable, "-m", "affordkb.cli", "run", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True, **kw)


def rows(out) -> list[dict]:
    path = out / RESULTS
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def test_three_tasks_end_to_end(tmp_path):
    p = affordkb(*THREE, "--trials", "1", "--method", "full", "--perception", "perceived,oracle", "--workers", "1",
                 "--out", str(tmp_path), "--quiet")
    out, err = p.communicate(timeout=1200)
    assert p.returncode == 0, err[-3000:]
    got = {(r["task"], r["perception"]): r for r in rows(tmp_path)}
    assert set(got) == {(t, m) for t in THREE for m in ("perceived", "oracle")}
    assert not any(r.get("error") for r in got.values()), [r["reason"] for r in got.values()]
    # The reasoning the tasks are about: the knife and the hammer are held by their handles. On the simulator's
    # models the pick succeeds; on perceived ones it may fail (a trial, not a law), but never by the blade or head.
    for task in ("cut_avoid_blade_grasp", "use_tool_functional_grasp"):
        assert got[task, "oracle"]["pick"] and got[task, "oracle"]["parts"] == ["handle"], got[task, "oracle"]["log"]
        assert set(got[task, "perceived"]["parts"]) <= {"handle", None}, got[task, "perceived"]["log"]
    for (_task, mode), r in got.items():
        assert r["seconds"] > 0 and set(r["goal"]) and r["seed"] >= 0 and r["contact"]
        assert r["code"] == runner.code_version()  # the commit that made the row (this checkout's)
        assert r["params"] == runner.data_version() and r["versions"]["mujoco"] == runner.software_versions()["mujoco"]
        assert r["steps"] > 0 or mode == "perceived"  # a perceived plan may find no acceptable grasp to execute
    report = (tmp_path / "report.md").read_text()
    assert "Table IV" in report and "Cut (avoid blade grasp)" in report
    assert "## Perception: perceived" in report and "## Perception: oracle" in report
    assert (tmp_path / "table4.png").stat().st_size > 1000
    assert "Table IV" in out  # the report is printed too


def test_a_killed_run_resumes_where_it_stopped(tmp_path):
    args = (THREE[2], THREE[0], "--trials", "2", "--method", "geometry", "--workers", "1", "--out", str(tmp_path),
            "--quiet")
    p = affordkb(*args)
    deadline = time.monotonic() + 600
    while len(rows(tmp_path)) < 1:
        assert p.poll() is None, p.stderr.read()[-3000:]
        assert time.monotonic() < deadline, "no trial finished in 10 minutes"
        time.sleep(0.5)
    os.killpg(p.pid, signal.SIGKILL)
    p.wait()
    first = rows(tmp_path)
    assert 1 <= len(first) < 4
    p = affordkb(*args)
    _, err = p.communicate(timeout=900)
    assert p.returncode == 0, err[-3000:]
    assert f"{len(first)} already in" in err
    final = rows(tmp_path)
    assert len(final) == 4 and len({row_key(r) for r in final}) == 4
    assert final[: len(first)] == first  # what was recorded before the kill is kept as it was
