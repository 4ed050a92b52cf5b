"""`affordkb run --engine ray` on a real two-node Ray cluster on this machine, against the local pool.

The cluster is what a user starts: `ray start --head` and one worker node `ray start --address HEAD`, each with
one CPU and a short temp dir under /tmp (Ray's AF_UNIX socket paths must stay under 108 bytes). The nodes take the
loopback addresses 127.0.0.2 and 127.0.0.3 (Ray replaces 127.0.0.1 by the machine's network address), so the
cluster's traffic stays on this machine. The cluster and its drivers share a token of their own (Ray 2.60's token
authentication), whatever ~/.ray/auth_token holds. `ray stop --force` in the finalizer ends every Ray process on the
machine (`ray stop` has no temp-dir option).
"""

from __future__ import annotations

import importlib.util
import json
import os
import re
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from affordkb.tasks.runner import RESULTS, row_key

ROOT = Path(__file__).resolve().parents[2]
RAY = str(Path(sys.executable).with_name("ray"))
HEAD, NODE = "127.0.0.2", "127.0.0.3"
TRIALS = ("place_in_container", "--trials", "2", "--method", "geometry", "--perception", "oracle", "--quiet")
AUTH = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32), "RAY_USAGE_STATS_ENABLED": "0"}
TIMINGS = {"seconds", "phase_seconds", "kb_seconds", "code"}  # the fields a run may change; and the commit

needs_ray = pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                               reason="Ray is not installed (the ray extra: pip install 'affordkb[ray]')")


def ray_cli(*args: str, env: dict) -> str:
    done = subprocess.run([RAY, *args], env=env, capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, f"ray {' '.join(args)}:\n{done.stdout[-2000:]}{done.stderr[-2000:]}"
    return done.stdout + done.stderr


@pytest.fixture(scope="module")
def cluster():
    """The head's address, once both nodes are up."""
    env = dict(os.environ, **AUTH)
    dirs = [tempfile.mkdtemp(prefix="akbr", dir="/tmp") for _ in range(2)]
    with socket.socket() as s:
        s.bind((HEAD, 0))
        port = s.getsockname()[1]
    address = f"{HEAD}:{port}"
    small = ("--num-cpus", "1", "--object-store-memory", str(100 * 2**20), "--disable-usage-stats")
    try:
        ray_cli("start", "--head", "--node-ip-address", HEAD, "--port", str(port), "--temp-dir", dirs[0],
                "--include-dashboard", "false", *small, env=env)
        ray_cli("start", "--address", address, "--node-ip-address", NODE, "--temp-dir", dirs[1], *small, env=env)
        deadline = time.monotonic() + 60
        while "/2.0 CPU" not in ray_cli("status", "--address", address, env=env):
            assert time.monotonic() < deadline, "the worker node did not join in 60 s"
            time.sleep(1)
        yield address
    finally:
        subprocess.run([RAY, "stop", "--force"], env=env, capture_output=True, timeout=120, check=False)
        for d in dirs:
            shutil.rmtree(d, ignore_errors=True)


def affordkb_run(*args: str, **env: str) -> subprocess.CompletedProcess:
    full = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), HF_HUB_OFFLINE="1", **env)
    full["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + full.get("PYTHONPATH", "")
    done = subprocess.run([sys.executable, "-m", "affordkb.cli", "run", *args], env=full, capture_output=True,
                          text=True, timeout=900, check=False)
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def rows(out: Path) -> dict[tuple, dict]:
    lines = (out / RESULTS).read_text().splitlines()
    got = {row_key(r): r for r in map(json.loads, lines)}
    assert len(got) == len(lines), "a trial recorded twice"
    return got


def same(row: dict) -> dict:
    """A row without its timings: the wall times in the log's lines too ("104 control steps, 2.8 s")."""
    out = {k: v for k, v in row.items() if k not in TIMINGS}
    out["log"] = [re.sub(r"\b\d+(\.\d+)? s\b", "T s", line) for line in row.get("log", [])]
    return out


@pytest.fixture(scope="module")
def local_rows(tmp_path_factory):
    out = tmp_path_factory.mktemp("local")
    affordkb_run(*TRIALS, "--workers", "2", "--out", str(out))
    return rows(out)


@pytest.mark.slow
@pytest.mark.cluster
@needs_ray
def test_ray_rows_are_the_local_pools(cluster, local_rows, tmp_path):
    done = affordkb_run(*TRIALS, "--workers", "2", "--engine", "ray", "--address", cluster, "--out", str(tmp_path),
                        **AUTH)
    assert "2 Ray actors of 1 CPU on the Ray cluster at" in done.stderr and "(2 nodes, 2 CPUs)" in done.stderr
    got = rows(tmp_path)
    assert set(got) == set(local_rows) and len(got) == 2
    for key, row in got.items():
        assert same(row) == same(local_rows[key]), key
        assert row["seconds"] > 0 and not row.get("error")


@pytest.mark.slow
@pytest.mark.cluster
@needs_ray
def test_a_trial_whose_actor_dies_is_run_again_and_recorded_once(cluster, local_rows, tmp_path):
    marker = tmp_path / "an-actor-died"
    done = affordkb_run(*TRIALS, "--workers", "2", "--engine", "ray", "--address", cluster,
                        "--out", str(tmp_path / "out"), AFFORDKB_RAY_TEST_EXIT_ONCE=str(marker), **AUTH)
    assert marker.exists(), "no actor died"
    assert done.stderr.count("died (") == 1 and "the trial goes to a new actor" in done.stderr, done.stderr[-3000:]
    got = rows(tmp_path / "out")
    assert set(got) == set(local_rows)
    for key, row in got.items():
        assert same(row) == same(local_rows[key]), key


def test_engine_ray_without_ray_says_what_to_install(monkeypatch, capsys, tmp_path):
    from affordkb.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` raises ImportError
    assert main(["run", "place_in_container", "--engine", "ray", "--out", str(tmp_path)]) == 2
    assert "pip install 'affordkb[ray]'" in capsys.readouterr().err
    assert main(["run", "place_in_container", "--address", "auto", "--out", str(tmp_path)]) == 2
    assert "--address names a Ray cluster: it needs --engine ray" in capsys.readouterr().err
    assert not (tmp_path / RESULTS).exists()


def test_only_the_ray_pool_imports_ray():
    src = ROOT / "src" / "affordkb"
    importers = sorted(str(p.relative_to(src)) for p in src.rglob("*.py")
                       if re.search(r"^\s*(import ray\b|from ray\b)", p.read_text(), re.M))
    assert importers == ["tasks/ray_pool.py"]
