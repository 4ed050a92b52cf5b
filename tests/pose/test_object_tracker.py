"""ObjectTracker (pose/object_tracker.py): anchors, the estimator and the Kalman filter on one object over time.

Frames are rendered with the repository's z-buffer (pose/render.py): a mug-like mesh (a cylinder and a box
handle) standing on a table, moved at constant velocity between frames 0.1 s apart, its depth with 1.5 mm of
seeded Gaussian noise. The true poses are known, so every frame's estimate can be judged.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scenery import look_at, table
from scipy.spatial.transform import Rotation

from affordkb.perception.frame import RGBDFrame
from affordkb.pose.object_tracker import FIRST_VIEW_COVARIANCE, ObjectTracker
from affordkb.pose.reference import from_mesh, view_origin
from affordkb.pose.render import render_depth

SIZE = 240
K = np.array([[220.0, 0.0, SIZE / 2], [0.0, 220.0, SIZE / 2], [0.0, 0.0, 1.0]])
SIGMA = 0.0015  # depth noise (m)
DT = 0.1  # s between frames
YAW0 = np.radians(20.0)  # the handle turned 20 degrees from the camera's side: in view
T0 = np.array([0.0, -0.12, 0.05])  # the mug's centre at frame 0 (its bottom on the table, z = 0)
VELOCITY = np.array([0.0, 0.05, 0.0])  # m/s: a slow push along y ...
YAW_RATE = 0.2  # rad/s: ... turning it about the vertical
TABLE = table()


CAMERA = look_at((0.6, 0.0, 0.4), (0.0, 0.0, 0.05))  # sees y from about -0.35 to 0.35 m at the mug


def mug_mesh() -> trimesh.Trimesh:
    body = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48)
    handle = trimesh.creation.box(extents=(0.03, 0.015, 0.06))
    handle.apply_translation((0.05, 0.0, 0.01))  # from the wall outwards, nearer the rim than the bottom
    return trimesh.util.concatenate([body, handle])


def pose(yaw: float, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    T[:3, 3] = t
    return T


def moving(t: float) -> np.ndarray:
    return pose(YAW0 + YAW_RATE * t, T0 + VELOCITY * t)


def render(mesh: trimesh.Trimesh, T: np.ndarray, time: float, rng) -> tuple[RGBDFrame, np.ndarray]:
    """The frame of the mesh at pose T on the table, and its mask (where the mesh is the nearest surface)."""
    d = render_depth(mesh.vertices, mesh.faces, T, K, CAMERA, (SIZE, SIZE))
    table = render_depth(TABLE.vertices, TABLE.faces, np.eye(4), K, CAMERA, (SIZE, SIZE))
    mask = (d > 0) & ((table == 0) | (d <= table))
    depth = np.where(mask, d, table)
    depth = np.where(depth > 0, depth + rng.normal(0.0, SIGMA, depth.shape), 0.0)
    return RGBDFrame(depth=depth, intrinsics=K, extrinsics=CAMERA, time=time), mask


def rotation_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(Rotation.from_matrix(Ra @ Rb.T).as_rotvec())))


@pytest.fixture(scope="module")
def mug(tmp_path_factory):
    mesh = mug_mesh()
    path = tmp_path_factory.mktemp("meshes") / "mug.ply"
    mesh.export(path)
    return mesh, from_mesh(path)


@pytest.fixture(scope="module")
def tracked(mug):
    """Twelve frames of the moving mug through one tracker: (tracker, statuses, errors, frames' truths)."""
    mesh, reference = mug
    rng = np.random.default_rng(7)
    tracker = ObjectTracker("mug0", reference)
    statuses, t_err, r_err = [], [], []
    for k in range(12):
        truth = moving(k * DT)
        frame, mask = render(mesh, truth, k * DT, rng)
        statuses.append(tracker.observe(frame, mask).status)
        t_err.append(float(np.linalg.norm(tracker.pose[:3, 3] - truth[:3, 3])))
        r_err.append(rotation_deg(tracker.pose[:3, :3], truth[:3, :3]))
    return tracker, statuses, np.array(t_err), np.array(r_err)


def test_the_tracker_initialises_then_corrects(tracked):
    tracker, statuses, _, _ = tracked
    assert statuses[0] == "initialised"
    assert statuses[1:] == ["corrected"] * 11
    assert tracker.state == "tracking"


def test_its_pose_error_stays_small(tracked):
    """Each frame's registration is good to a fraction of a millimetre here (the test of the estimator shows
    it); the filter must keep it so: 3 mm and 2 degrees leave room for the filter's lag on the first frames."""
    _, _, t_err, r_err = tracked
    assert t_err.max() < 0.003, t_err
    assert r_err.max() < 2.0, r_err


def test_the_filter_learns_the_velocity_and_predicts_with_it(mug):
    """After a few corrections the filter's velocity is the mug's; predicting half a frame ahead moves the pose
    by v * 0.05 s (2.5 mm) and turns it by 0.01 rad, within what the registration noise leaves (1 mm, 0.5 deg)."""
    mesh, reference = mug
    rng = np.random.default_rng(3)
    tracker = ObjectTracker("mug0", reference)
    for k in range(8):
        frame, mask = render(mesh, moving(k * DT), k * DT, rng)
        tracker.observe(frame, mask)
    w, v = tracker.filter.velocity
    np.testing.assert_allclose(v, VELOCITY, atol=0.01)
    assert abs(w[2] - YAW_RATE) < 0.1
    before, t = tracker.pose, 7 * DT
    ahead = tracker.predict(t + 0.05)
    np.testing.assert_allclose(ahead[:3, 3] - before[:3, 3], VELOCITY * 0.05, atol=0.001)
    assert abs(rotation_deg(ahead[:3, :3], before[:3, :3]) - np.degrees(YAW_RATE * 0.05)) < 0.5
    truth = moving(t + 0.05)
    assert np.linalg.norm(ahead[:3, 3] - truth[:3, 3]) < 0.003
    # the prediction is the tracker's pose now, and the next frame corrects from there
    np.testing.assert_array_equal(tracker.pose, ahead)
    frame, mask = render(mesh, moving(8 * DT), 8 * DT, rng)
    assert tracker.observe(frame, mask).status == "corrected"


def test_a_frame_with_an_empty_mask_gives_no_anchor_and_the_track_coasts(mug):
    mesh, reference = mug
    rng = np.random.default_rng(5)
    tracker = ObjectTracker("mug0", reference)
    for k in range(4):
        frame, mask = render(mesh, moving(k * DT), k * DT, rng)
        tracker.observe(frame, mask)
    frame, _ = render(mesh, moving(4 * DT), 4 * DT, rng)
    obs = tracker.observe(frame, np.zeros(frame.shape, dtype=bool))
    assert obs.status == "no anchor" and obs.estimate is None and "empty" in obs.detail
    assert tracker.state == "tracking"
    assert tracker.filter.time == pytest.approx(4 * DT)  # it predicted to the frame's time
    frame, mask = render(mesh, moving(5 * DT), 5 * DT, rng)
    assert tracker.observe(frame, mask).status == "corrected"
    assert np.linalg.norm(tracker.pose[:3, 3] - moving(5 * DT)[:3, 3]) < 0.003


def test_a_jump_of_30_cm_is_gated_or_reinitialised_and_the_tracker_finds_the_object_again(mug):
    """The mug is put down 30 cm away between two frames (not a motion the filter allows: its gate or the
    refinement must reject it); within three frames the pose is on the mug again."""
    mesh, reference = mug
    rng = np.random.default_rng(11)
    tracker = ObjectTracker("mug0", reference)
    jump = np.array([0.0, 0.30, 0.0])

    def truth(k: int) -> np.ndarray:
        T = pose(YAW0, T0 + VELOCITY * k * DT)
        if k >= 4:
            T[:3, 3] += jump
        return T

    statuses = []
    for k in range(4):
        frame, mask = render(mesh, truth(k), k * DT, rng)
        statuses.append(tracker.observe(frame, mask).status)
    assert statuses == ["initialised", "corrected", "corrected", "corrected"]
    errors = []
    for k in range(4, 8):
        frame, mask = render(mesh, truth(k), k * DT, rng)
        statuses.append(tracker.observe(frame, mask).status)
        pose_now = tracker.pose
        errors.append(np.inf if pose_now is None else float(np.linalg.norm(pose_now[:3, 3] - truth(k)[:3, 3])))
    assert statuses[4] in ("gated", "reinitialised"), statuses
    assert min(errors[:3]) < 0.005, (statuses, errors)
    assert errors[-1] < 0.005, (statuses, errors)
    assert rotation_deg(tracker.pose[:3, :3], truth(7)[:3, :3]) < 3.0


def test_model_free_the_first_frame_is_the_view_origin(mug):
    mesh, _ = mug
    rng = np.random.default_rng(2)
    tracker = ObjectTracker("mug0", None)
    frame, mask = render(mesh, moving(0.0), 0.0, rng)
    obs = tracker.observe(frame, mask)
    assert obs.status == "initialised"
    expected = view_origin(frame.points(mask))
    np.testing.assert_allclose(obs.estimate.pose, expected, atol=1e-12)
    np.testing.assert_allclose(tracker.pose, expected, atol=1e-12)
    np.testing.assert_array_equal(obs.estimate.covariance, FIRST_VIEW_COVARIANCE)
    assert tracker.reference is not None and tracker.reference.source == "fused:1"


def test_model_free_tracks_the_motion_since_the_first_view(mug):
    """The reference's frame is the first view's (X in the object's frame, unknown and fixed), so the
    estimated pose is T_k = G_k X and its motion T_k T_0^-1 is the object's true motion M_k = G_k G_0^-1.

    Compared where it matters, at the reference's origin (the first view's centroid c, on the mug): the
    estimate puts it at t(T_k), the truth at M_k c; and the turn R(T_k) R(T_0)^T against R(M_k). (Compared
    at the world origin, 12 cm away, every 0.1 degree of turn would cost 0.2 mm more.)

    Tolerances: without a mesh the reference is the first view's points, so each frame registers a noisy view
    to a noisy view, and the mug's turn about its axis is fixed by its handle's hundred-odd points alone. A
    turn off by 4 degrees moves the handle (5 cm out) by 3.5 mm, about twice the depth noise: the registration
    cannot promise better per frame; the origin, on the body, moves with the body's fit (3 mm). On average over
    the sequence the turn must be better (2 degrees); a track that slipped (the handle lost, or drifting as a
    frame-to-frame chain would) is off by far more and keeps growing."""
    mesh, _ = mug
    rng = np.random.default_rng(4)
    tracker = ObjectTracker("mug0", None)
    first_pose = first_truth = None
    turn_errors = []
    for k in range(10):
        truth = moving(k * DT)
        frame, mask = render(mesh, truth, k * DT, rng)
        obs = tracker.observe(frame, mask)
        assert obs.status == ("initialised" if k == 0 else "corrected"), (k, obs)
        if k == 0:
            first_pose, first_truth = tracker.pose, truth
            continue
        motion = truth @ np.linalg.inv(first_truth)
        origin = motion[:3, :3] @ first_pose[:3, 3] + motion[:3, 3]
        assert np.linalg.norm(tracker.pose[:3, 3] - origin) < 0.003, k
        turn_errors.append(rotation_deg(tracker.pose[:3, :3] @ first_pose[:3, :3].T, motion[:3, :3]))
    assert max(turn_errors) < 4.0, turn_errors
    assert np.mean(turn_errors) < 2.0, turn_errors
    assert rotation_deg(motion[:3, :3], np.eye(3)) > 9.0  # it did turn: 0.2 rad/s for 0.9 s
    assert tracker.model_free and tracker.state == "tracking"


def test_without_the_filter_every_frame_is_estimated_from_scratch(mug):
    mesh, reference = mug
    rng = np.random.default_rng(6)
    tracker = ObjectTracker("mug0", reference, filter=False)
    for k in range(2):
        frame, mask = render(mesh, moving(k * DT), k * DT, rng)
        obs = tracker.observe(frame, mask)
        assert obs.status == "initialised" and obs.estimate.hypotheses > 0
        assert np.linalg.norm(tracker.pose[:3, 3] - moving(k * DT)[:3, 3]) < 0.003
    assert tracker.predict(5.0) is tracker.pose  # no filter: the last estimate stands
