"""`affordkb pose`, `affordkb pose-eval` and `affordkb meshes` run through the real CLI (affordkb.cli.main).

The simulator's runs are marked slow; bad input and the mesh export need no simulator.
"""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from affordkb import cli
from affordkb.kb.namespace import AKB
from affordkb.kb.store import knowledge_graph
from affordkb.pose.reference import MeshRegistry

needs_sim = pytest.mark.skipif(importlib.util.find_spec("robosuite") is None or importlib.util.find_spec("mujoco")
                               is None, reason="needs the sim extra (robosuite, mujoco)")


def run(capsys, *argv: str) -> tuple[int, str, str]:
    capsys.readouterr()  # drop anything printed before
    rc = cli.main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def rotation_deg(Ra, Rb) -> float:
    return float(np.degrees(np.linalg.norm(Rotation.from_matrix(np.asarray(Ra) @ np.asarray(Rb).T).as_rotvec())))


# -- meshes ----------------------------------------------------------------------------------------------
def test_meshes_writes_the_scenes_meshes_and_a_registry_meshregistry_reads(capsys, tmp_path):
    out_dir = tmp_path / "meshes"
    rc, out, _ = run(capsys, "meshes", "--scene", "mug", "--out", str(out_dir))
    assert rc == 0
    assert (out_dir / "mug0.ply").is_file() and (out_dir / "meshes.ttl").is_file()
    assert "wrote 1 meshes" in out and "meshes.ttl" in out
    reg = MeshRegistry(knowledge_graph(), [out_dir / "meshes.ttl"])
    assert reg.mesh_for("mug0", AKB.Mug) == (out_dir / "mug0.ply").resolve()
    ref = reg.reference("mug0", AKB.Mug)
    assert ref.mesh is not None and len(ref.mesh.faces) > 0 and 0.05 < ref.diameter < 0.3


# -- bad input -------------------------------------------------------------------------------------------
def test_frame_without_mesh_is_bad_input(capsys, tmp_path):
    rc, out, err = run(capsys, "pose", "--frame", str(tmp_path / "f.npz"), "--object", "mug0")
    assert rc == 2 and out == ""
    assert "affordkb pose: error:" in err and "--frame needs --mesh FILE" in err


def test_an_unknown_object_in_a_scene_is_bad_input(capsys):
    rc, _, err = run(capsys, "pose", "--scene", "mug", "--object", "teapot7")
    assert rc == 2
    assert "no object 'teapot7' in scene mug" in err and "mug0" in err  # it lists the scene's objects


def test_a_frame_file_that_does_not_exist_is_bad_input(capsys, tmp_path):
    mesh = tmp_path / "m"
    run(capsys, "meshes", "--scene", "mug", "--out", str(mesh))
    missing = tmp_path / "nope.npz"
    rc, _, err = run(capsys, "pose", "--frame", str(missing), "--mesh", str(mesh / "mug0.ply"), "--object", "mug0")
    assert rc == 2
    assert f"cannot use frame {missing}" in err


def test_scene_and_frame_together_is_bad_input(capsys, tmp_path):
    rc, _, err = run(capsys, "pose", "--scene", "mug", "--frame", str(tmp_path / "f.npz"), "--object", "mug0")
    assert rc == 2 and "not both or neither" in err


# -- the simulator ---------------------------------------------------------------------------------------
@pytest.mark.slow
@needs_sim
def test_pose_in_a_scene_then_from_the_saved_frame_without_the_simulator(capsys, tmp_path):
    frame = tmp_path / "frame.npz"
    rc, out, _ = run(capsys, "pose", "--scene", "mug", "--object", "mug0", "--json", "--save-frame", str(frame))
    assert rc == 0
    scene = json.loads(out)
    assert {"R", "t", "fitness", "covariance", "add", "adds"} <= scene.keys()
    R, t, C = np.array(scene["R"]), np.array(scene["t"]), np.array(scene["covariance"])
    assert R.shape == (3, 3) and t.shape == (3,) and C.shape == (6, 6)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-5)
    np.testing.assert_allclose(C, C.T, atol=1e-12)
    assert np.all(np.diag(C) > 0)
    assert scene["fitness"] >= 0.5
    assert scene["add"] < 0.02 and scene["adds"] < 0.02
    assert frame.is_file()

    mesh_dir = tmp_path / "meshes"
    assert run(capsys, "meshes", "--scene", "mug", "--out", str(mesh_dir))[0] == 0
    rc, out, _ = run(capsys, "pose", "--frame", str(frame), "--mesh", str(mesh_dir / "mug0.ply"), "--object",
                     "mug0", "--json")
    assert rc == 0
    saved = json.loads(out)
    assert "add" not in saved  # no simulator: nothing to compare with
    assert saved["reference"] == f"mesh:{mesh_dir / 'mug0.ply'}"
    # the same view; the mask differs (the frame's true segmentation, not the noisy detector's), so not equal,
    # but both poses are within 2 cm of the truth: close to each other
    assert np.linalg.norm(np.array(saved["t"]) - t) < 0.01
    assert rotation_deg(saved["R"], R) < 10.0


@pytest.mark.slow
@needs_sim
def test_pose_eval_prints_the_four_variants(capsys):
    rc, out, _ = run(capsys, "pose-eval", "--categories", "Mug", "--frames", "3", "--json")
    assert rc == 0
    data = json.loads(out)
    rows = data["rows"]
    assert [r["variant"] for r in rows] == ["full", "no tracking", "true-mask anchors", "model-free"]
    for r in rows:
        assert r["category"] == "Mug" and r["frames"] == 3
        for key in ("adds_auc", "add_auc", "ar"):
            assert 0.0 <= r[key] <= 1.0, (r["variant"], key, r[key])
        assert r["fps"] > 0
    assert [s["variant"] for s in data["summary"]] == [r["variant"] for r in rows]
    assert set(data["paper"]) == {"adds_auc", "add_auc", "ar"}


def test_pose_eval_refuses_an_unknown_category(capsys):
    rc, _, err = run(capsys, "pose-eval", "--categories", "Teapot", "--frames", "3")
    assert rc == 2 and "unknown categories ['Teapot']" in err
