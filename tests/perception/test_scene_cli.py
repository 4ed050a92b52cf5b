"""`affordkb scene` as a user runs it: a real simulator frame, a picture, and Turtle that loads back."""

import subprocess
import sys

import pytest

pytestmark = pytest.mark.slow


def test_scene_show_and_ttl(tmp_path, cli_env):
    png, ttl = tmp_path / "mug.png", tmp_path / "mug.ttl"
    cli_env["MUJOCO_GL"] = cli_env.get("MUJOCO_GL", "egl")
    # The relation on exact masks (oracle); the sim detector's mask noise can turn "on" into "beside" (the README's
    # perceived-vs-oracle section says how often), which is what a perceived run is for, not this test.
    r = subprocess.run([sys.executable, "-m", "affordkb.cli", "scene", "mug-on-plate", "--encoder", "lexical",
                        "--perception", "oracle", "--show", str(png), "--ttl", str(ttl)], capture_output=True,
                       text=True, env=cli_env, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    assert "2 objects detected of 2" in r.stdout and "mug0 on plate0" in r.stdout
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    r = subprocess.run([sys.executable, "-m", "affordkb.cli", "query", "--scene", str(ttl),
                        "triple(akb:plate0, akb:supporting, akb:mug0)"], capture_output=True, text=True,
                       env=cli_env, timeout=120)
    assert r.returncode == 0 and "true." in r.stdout, r.stdout + r.stderr


def test_unknown_scene_is_a_clear_error(cli_env):
    r = subprocess.run([sys.executable, "-m", "affordkb.cli", "scene", "moonbase"], capture_output=True, text=True,
                       env=cli_env, timeout=300)
    assert r.returncode == 2 and "no built-in scene 'moonbase'" in r.stderr and "clutter" in r.stderr
