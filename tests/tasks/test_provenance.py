"""What a trial row records of what made it, and a run that refuses to add to rows of another experiment."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import pytest

from affordkb import paths
from affordkb.tasks import runner
from affordkb.tasks.runner import RESULTS, MixedRows, Trial, check_provenance, provenance


def row(**kw) -> dict:
    base = {"task": "place_in_container", "method": "geometry", "trial": 0, "seed": 1, "disturb": [],
            "perception": "perceived", "contact": runner.contact_settings(), **provenance()}
    return {**base, **kw}


def test_a_row_of_this_code_data_and_mode_may_be_added_to():
    check_provenance([row()], {"perceived"})
    check_provenance([], {"oracle"})


@pytest.mark.parametrize("change, named", [
    ({"code": "0000000"}, "code 0000000"),
    ({"params": "ffffffffffff"}, "params ffffffffffff"),
    ({"perception": "oracle"}, "1 row in oracle mode"),
    ({"versions": {"mujoco": "0.0.1"}}, "versions mujoco 0.0.1"),
])
def test_rows_of_another_commit_data_or_mode_are_refused_naming_them(change, named):
    with pytest.raises(MixedRows, match=named) as e:
        check_provenance([row(), row(trial=1, **change)], {"perceived"})
    assert "--allow-mixed" in str(e.value)


@pytest.mark.parametrize("change, named", [
    ({"code": "0000000"}, "code 0000000 \\(the driver: "),
    ({"versions": {**provenance()["versions"], "mujoco": "0.0.1"}}, "mujoco 0.0.1"),
])
def test_a_ray_node_running_another_experiment_is_refused_unless_mixing_is_allowed(change, named):
    from affordkb.tasks.ray_pool import check_actor

    theirs = {**provenance(), **change}
    with pytest.raises(MixedRows, match=named) as e:
        check_actor("node7 pid 42", theirs)
    assert "node7 pid 42" in str(e.value) and "--allow-mixed" in str(e.value)
    check_actor("node7 pid 42", theirs, allow_mixed=True)  # its rows then record their own versions
    check_actor("node7 pid 42", provenance())


def test_rows_from_before_provenance_was_recorded_count_as_another_version():
    old = {k: v for k, v in row().items() if k not in ("code", "params", "versions")}
    with pytest.raises(MixedRows, match="unrecorded"):
        check_provenance([old], {"perceived"})


def test_the_data_fingerprint_follows_the_knowledge_files(tmp_path, monkeypatch):
    here = runner.data_version.__wrapped__()
    assert here == runner.data_version()
    assert any(p.name == "params.ttl" for p in runner.data_files())
    assert any(p.name == "params.json" and p.parent.name == "sim" for p in runner.data_files())
    for d in ("ontology", "kb", "rules"):
        shutil.copytree(paths.root() / d, tmp_path / d)
    monkeypatch.setenv("AFFORDKB_HOME", str(tmp_path))
    assert runner.data_version.__wrapped__() == here  # the same files elsewhere: the same experiment
    with open(tmp_path / "kb" / "params.ttl", "a", encoding="utf-8") as f:
        f.write("\n# a threshold edited\n")
    assert runner.data_version.__wrapped__() != here


def test_the_data_fingerprint_does_not_depend_on_where_the_files_sort(monkeypatch):
    # A root that sorts after the package (a checkout in /tmp/cc.x, its knowledge copied to /tmp/pytest-...)
    # listed the files in another order: the same files gave another fingerprint.
    here = runner.data_version.__wrapped__()
    files = runner.data_files()
    monkeypatch.setattr(runner, "data_files", lambda: list(reversed(files)))
    assert runner.data_version.__wrapped__() == here


def test_a_run_into_a_folder_of_another_commit_stops_before_any_trial(tmp_path):
    (tmp_path / RESULTS).write_text(json.dumps(row(code="0000000")) + "\n")
    trials = [Trial("place_in_container", "geometry", 1, 2)]
    with pytest.raises(MixedRows, match="0000000"):
        runner.run(trials, tmp_path, progress=False)
    assert len((tmp_path / RESULTS).read_text().splitlines()) == 1  # nothing ran, nothing was written


def test_the_cli_says_what_is_mixed_and_exits_2(tmp_path):
    (tmp_path / RESULTS).write_text(json.dumps(row(perception="oracle")) + "\n")
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), HF_HUB_OFFLINE="1")
    p = subprocess.run([sys.executable, "-m", "affordkb.cli", "run", "place_in_container", "--trials", "1",
                        "--method", "geometry", "--out", str(tmp_path), "--quiet"],
                       env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 2, p.stderr[-2000:]
    assert "1 row in oracle mode" in p.stderr and "--allow-mixed" in p.stderr
