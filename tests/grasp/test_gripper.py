"""The Panda hand model against robosuite's PandaGripper, measured in MuJoCo."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import fcl
import numpy as np
import pytest

from affordkb.grasp.gripper import PandaHand

# Vertices of a MuJoCo geom may stick out of its box by this much (float noise in the meshes).
TOL = 2e-4


def _gripper_xml() -> Path:
    spec = importlib.util.find_spec("robosuite")
    if spec is None:
        pytest.skip("robosuite not installed")
    return Path(spec.submodule_search_locations[0]) / "models/assets/grippers/panda_gripper.xml"


@pytest.fixture(scope="module")
def mj():
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_path(str(_gripper_xml()))
    return mujoco, model


def _geom_points(mujoco, model, data, name: str) -> np.ndarray:
    """World vertices of a collision geom (meshes as MuJoCo collides them; boxes by their corners)."""
    g = model.geom(name).id
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
        mid = model.geom_dataid[g]
        v = model.mesh_vert[model.mesh_vertadr[mid]:model.mesh_vertadr[mid] + model.mesh_vertnum[mid]]
    else:
        s = model.geom_size[g]
        v = np.array([[i * s[0], j * s[1], k * s[2]] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])
    return v @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]


def _in_frame(data, model, pts: np.ndarray) -> np.ndarray:
    site = model.site("grip_site").id
    return (pts - data.site_xpos[site]) @ data.site_xmat[site].reshape(3, 3)


def _inside_any(pts: np.ndarray, boxes: list[np.ndarray]) -> np.ndarray:
    inside = np.zeros(len(pts), dtype=bool)
    for c in boxes:
        lo, hi = c.min(axis=0) - TOL, c.max(axis=0) + TOL
        inside |= np.all((pts >= lo) & (pts <= hi), axis=1)
    return inside


def test_load_and_sizes():
    hand = PandaHand.load()
    assert hand.max_opening == pytest.approx(0.08)
    assert 0.07 < hand.usable_opening <= hand.max_opening
    assert hand.fits(0.07) and not hand.fits(0.076)
    pieces = hand.pieces(np.eye(4), 0.03)
    assert len(pieces) == 7 and all(isinstance(p, fcl.CollisionObject) for p in pieces)
    assert sorted(hand.piece_kinds) == ["finger"] * 4 + ["pad"] * 2 + ["palm"]


def test_pads_open_to_width_plus_clearance():
    hand = PandaHand.load()
    pose = np.eye(4)
    pose[:3, :3] = np.array([[0, 0, 1], [0, 1, 0], [-1, 0, 0]]).T  # some rotation: closing along -z world
    pose[:3, 3] = (0.1, -0.2, 0.9)
    width = 0.05
    pads = [p for p in hand.placed(pose, width + hand.clearance) if p.kind == "pad"]
    local = [(p.corners - pose[:3, 3]) @ pose[:3, :3] for p in pads]
    inner = sorted(np.abs(c[:, 0]).min() for c in local)
    assert inner == pytest.approx([(width + hand.clearance) / 2] * 2, abs=1e-9)
    # pieces() places fcl boxes where the corners say: a point just inside a pad collides with it.
    probe = fcl.CollisionObject(fcl.Sphere(1e-4), fcl.Transform(pads[0].corners.mean(axis=0)))
    assert any(fcl.collide(probe, o, fcl.CollisionRequest(), fcl.CollisionResult()) for o in
               hand.pieces(pose, width))


@pytest.mark.parametrize("q", [0.005, 0.02, 0.04])
def test_boxes_contain_and_match_the_simulated_hand(mj, q):
    """Every collision vertex of palm, fingers and pads lies in our boxes; the faces that matter coincide."""
    mujoco, model = mj
    data = mujoco.MjData(model)
    data.qpos[:] = [q, -q]
    mujoco.mj_forward(model, data)
    hand = PandaHand.load()
    pads_sim = {n: _in_frame(data, model, _geom_points(mujoco, model, data, n))
                for n in ("finger1_pad_collision", "finger2_pad_collision")}
    gap = pads_sim["finger2_pad_collision"][:, 0].min() - pads_sim["finger1_pad_collision"][:, 0].max()
    ours = {p.name: p.corners for p in hand.placed(np.eye(4), gap)}
    by_kind = {k: [ours[n] for n, kk in zip(hand.piece_names, hand.piece_kinds) if kk == k] for k in
               ("palm", "finger", "pad")}
    groups = {"hand_collision": "palm", "finger1_collision": "finger", "finger2_collision": "finger",
              "finger1_pad_collision": "pad", "finger2_pad_collision": "pad"}
    for geom, kind in groups.items():
        pts = _in_frame(data, model, _geom_points(mujoco, model, data, geom))
        assert _inside_any(pts, by_kind[kind]).all(), f"{geom} sticks out of the {kind} boxes"
    # The faces a grasp depends on: pad faces, palm face, fingertip.
    palm = by_kind["palm"][0]
    hand_pts = _in_frame(data, model, _geom_points(mujoco, model, data, "hand_collision"))
    assert palm[:, 2].max() == pytest.approx(hand_pts[:, 2].max(), abs=5e-4)
    fingers = np.vstack(by_kind["finger"])
    tip = _in_frame(data, model, _geom_points(mujoco, model, data, "finger1_collision"))
    assert fingers[:, 2].max() == pytest.approx(tip[:, 2].max(), abs=5e-4)
    for pts in pads_sim.values():
        box = next(c for c in by_kind["pad"] if np.sign(c[:, 0].mean()) == np.sign(pts[:, 0].mean()))
        assert box.min(axis=0) == pytest.approx(pts.min(axis=0), abs=5e-4)
        assert box.max(axis=0) == pytest.approx(pts.max(axis=0), abs=5e-4)


def test_usable_opening_fits_in_the_simulated_hand(mj):
    """Commanded fully open, the simulated pads end up just over ``usable_opening`` apart."""
    mujoco, model = mj
    model.opt.gravity[:] = 0.0
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT  # the closed pads overlap at rest
    data = mujoco.MjData(model)
    data.ctrl[:] = [0.04, -0.04]
    for _ in range(4000):
        mujoco.mj_step(model, data)
    left, right = (_in_frame(data, model, _geom_points(mujoco, model, data, n))
                   for n in ("finger1_pad_collision", "finger2_pad_collision"))
    gap = right[:, 0].min() - left[:, 0].max()
    hand = PandaHand.load()
    assert gap == pytest.approx(0.079, abs=2e-4)
    assert gap - 0.003 < hand.usable_opening < gap
