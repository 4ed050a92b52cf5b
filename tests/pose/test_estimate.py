"""The geometric estimator and its references (pose/estimate.py, pose/reference.py).

References are made as a user makes them: a mesh (trimesh) written to a .ply file and read by ``from_mesh``.
The observed points are the mesh's depth rendered at a known pose by the repository's z-buffer
(pose/render.py) into an RGB-D frame, standing on a table, so the estimator gets a real partial view (its far
side hidden by itself, its bottom by the table) with 1.5 mm of seeded Gaussian depth noise.

The mug is a closed cylinder with a box handle nearer its rim than its bottom, so no rotation maps it onto
itself; its pose is only as well defined as its handle is seen, and every mug pose here has the handle in view.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import trimesh
from scenery import look_at, table
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from affordkb.kb.namespace import AKB
from affordkb.kb.store import knowledge_graph
from affordkb.perception.frame import RGBDFrame
from affordkb.pose import metrics
from affordkb.pose.anchors import cut_anchor
from affordkb.pose.errors import PoseInputError, PoseLost
from affordkb.pose.estimate import GeometricEstimator
from affordkb.pose.params import pose_params
from affordkb.pose.reference import MeshRegistry, from_mesh, fused, view_origin
from affordkb.pose.render import render_depth

SIZE = 240
K = np.array([[220.0, 0.0, SIZE / 2], [0.0, 220.0, SIZE / 2], [0.0, 0.0, 1.0]])
SIGMA = 0.0015  # depth noise (m)
PARAMS = pose_params().estimate
TABLE = table()  # its top is the world's z = 0


CAMERA = look_at((0.45, -0.2, 0.35), (0.0, 0.0, 0.05))  # 0.6 m away, 35 degrees above the table


def mug_parts() -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    body = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=48)
    handle = trimesh.creation.box(extents=(0.03, 0.015, 0.06))
    handle.apply_translation((0.05, 0.0, 0.01))  # from the wall outwards, nearer the rim than the bottom
    return body, handle


def mug_mesh() -> trimesh.Trimesh:
    return trimesh.util.concatenate(list(mug_parts()))


def pose(R=None, t=(0.0, 0.0, 0.0)) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = np.eye(3) if R is None else R, t
    return T


def upright(yaw_deg: float) -> np.ndarray:
    return pose(Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix(), (0.01, -0.02, 0.05))


def lying(yaw_deg: float) -> np.ndarray:
    """On its side (its axis horizontal, the handle sideways), then turned about the vertical."""
    return pose(Rotation.from_euler("xz", [90.0, yaw_deg], degrees=True).as_matrix(), (0.0, 0.02, 0.04))


def render(mesh: trimesh.Trimesh, T: np.ndarray, rng, sigma: float = SIGMA, camera: np.ndarray = CAMERA
           ) -> tuple[RGBDFrame, np.ndarray]:
    """The frame of the mesh at pose T on the table, and its mask (where the mesh is the nearest surface)."""
    d = render_depth(mesh.vertices, mesh.faces, T, K, camera, (SIZE, SIZE))
    table = render_depth(TABLE.vertices, TABLE.faces, np.eye(4), K, camera, (SIZE, SIZE))
    mask = (d > 0) & ((table == 0) | (d <= table))
    depth = np.where(mask, d, table)
    depth = np.where(depth > 0, depth + rng.normal(0.0, sigma, depth.shape), 0.0)
    return RGBDFrame(depth=depth, intrinsics=K, extrinsics=camera), mask


def observe(mesh: trimesh.Trimesh, T: np.ndarray, seed: int = 0, sigma: float = SIGMA):
    frame, mask = render(mesh, T, np.random.default_rng(seed), sigma)
    return cut_anchor(frame, mask, "obj")


def handle_pixels(T: np.ndarray, seed: int = 0) -> int:
    """How many of the mug's observed pixels are its handle's (the handle rendered alone, same depth)."""
    _, handle = mug_parts()
    frame, mask = render(mug_mesh(), T, np.random.default_rng(seed), 0.0)
    d = render_depth(handle.vertices, handle.faces, T, K, CAMERA, (SIZE, SIZE))
    return int(((d > 0) & mask & (np.abs(d - frame.depth) < 1e-6)).sum())


def rotation_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(np.linalg.norm(Rotation.from_matrix(Ra @ Rb.T).as_rotvec())))


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshes")
    out = {}
    for name, mesh in (("mug", mug_mesh()), ("cylinder", trimesh.creation.cylinder(radius=0.035, height=0.12,
                                                                                    sections=48)),
                       ("box", trimesh.creation.box(extents=(0.14, 0.05, 0.2)))):
        mesh.export(folder / f"{name}.ply")
        out[name] = (mesh, folder / f"{name}.ply")
    return out


@pytest.fixture(scope="module")
def mug(meshes):
    mesh, path = meshes["mug"]
    return mesh, from_mesh(path)


@pytest.fixture(scope="module")
def cylinder(meshes):
    mesh, path = meshes["cylinder"]
    return mesh, from_mesh(path, symmetry="rotational")


ESTIMATOR = GeometricEstimator()


# -- from scratch --------------------------------------------------------------------------------------------
@pytest.mark.parametrize("truth", [upright(20), upright(90), upright(230), upright(300), lying(30), lying(300)],
                         ids=["upright-20", "upright-90", "upright-230", "upright-300", "lying-30", "lying-300"])
def test_from_scratch_the_mugs_pose_is_recovered(mug, truth):
    mesh, reference = mug
    assert handle_pixels(truth) > 50  # the handle is in view: the pose is defined by what the camera sees
    est = ESTIMATOR.estimate(observe(mesh, truth), reference)
    assert est.hypotheses > 1  # a global search, not a refinement
    assert np.linalg.norm(est.t - truth[:3, 3]) < 0.01
    assert rotation_deg(est.R, truth[:3, :3]) < 10.0
    R, t = truth[:3, :3], truth[:3, 3]
    assert metrics.adds(est.R, est.t, R, t, reference.points) < 0.005
    assert metrics.add(est.R, est.t, R, t, reference.points) < 0.005
    assert est.fitness > 0.9 and est.rmse < 2 * SIGMA
    assert est.covariance.shape == (6, 6) and np.all(np.linalg.eigvalsh(est.covariance) > 0)


@pytest.mark.parametrize("yaw", [70, 100, 250])
def test_from_scratch_an_upright_mug_between_the_yaw_hypotheses(mug, yaw):
    mesh, reference = mug
    truth = upright(yaw)
    assert handle_pixels(truth) > 50
    est = ESTIMATOR.estimate(observe(mesh, truth), reference)
    assert rotation_deg(est.R, truth[:3, :3]) < 10.0


@pytest.mark.parametrize("truth", [upright(35), lying(25)], ids=["upright", "lying"])
def test_a_cylinders_turn_about_its_axis_is_free_adds_is_small(cylinder, truth):
    mesh, reference = cylinder
    est = ESTIMATOR.estimate(observe(mesh, truth), reference)
    assert metrics.adds(est.R, est.t, truth[:3, :3], truth[:3, 3], reference.points) < 0.004
    # the axis agrees (up to its sign: a closed cylinder is also the same upside down)
    assert abs(est.R[:, 2] @ truth[:3, 2]) > np.cos(np.radians(5))
    # with a symmetric reference the axis-up orientations are tried once each, not at every yaw
    assert est.hypotheses == 2 + 4 * PARAMS.yaw_hypotheses


@pytest.mark.parametrize("truth", [upright(35), lying(25)], ids=["upright", "lying"])
def test_a_cylinders_covariance_is_large_about_its_axis(cylinder, truth):
    mesh, reference = cylinder
    est = ESTIMATOR.estimate(observe(mesh, truth), reference)
    axis = est.R[:, 2]  # the cylinder's axis in the world: the rotation error is world-frame
    C = est.covariance[:3, :3]
    across = np.linalg.svd(axis[None])[2][1:]  # two unit vectors across the axis
    about_axis = axis @ C @ axis
    assert all(about_axis > 20 * (u @ C @ u) for u in across), (about_axis, [u @ C @ u for u in across])


def test_the_reported_covariance_matches_the_scatter_over_noise_draws(mug):
    """30 draws of the depth noise, each refined from the true pose: the translation error's empirical
    standard deviation per world axis is within a factor of 3 of the reported one (the draws are seeded; the
    ratio measured is 0.7-0.9, and the standard deviation of a 30-sample estimate is 13 % of itself)."""
    mesh, reference = mug
    truth = upright(20)
    errors, reported = [], []
    for seed in range(30):
        est = ESTIMATOR.estimate(observe(mesh, truth, seed=100 + seed), reference, prior=truth)
        assert est.hypotheses == 0
        errors.append(est.t - truth[:3, 3])
        reported.append(np.sqrt(np.diag(est.covariance)[3:]))
    empirical = np.std(errors, axis=0, ddof=1)
    ratio = empirical / np.mean(reported, axis=0)
    assert np.all(ratio > 1 / 3) and np.all(ratio < 3), ratio
    assert np.all(np.abs(np.mean(errors, axis=0)) < 0.001)  # and no bias beyond a millimetre


# -- lost, bad input, refinement ------------------------------------------------------------------------------
def test_points_of_another_object_are_lost_not_a_wrong_pose(mug):
    mesh, reference = mug
    plate = trimesh.creation.cylinder(radius=0.12, height=0.012, sections=64)
    anchor = observe(plate, pose(t=(0.0, 0.0, 0.006)))
    with pytest.raises(PoseLost) as err:
        ESTIMATOR.estimate(anchor, reference)
    assert err.value.fitness < PARAMS.min_fitness and err.value.threshold == PARAMS.min_fitness
    assert err.value.name == "obj" and "no pose of obj fits" in str(err.value)


def test_too_few_observed_points_is_bad_input(mug):
    mesh, reference = mug
    anchor = observe(mesh, upright(20))
    few = dataclasses.replace(anchor, points=anchor.points[:10])
    with pytest.raises(PoseInputError, match=f"obj has 10 observed points; estimation needs {PARAMS.min_points}"):
        ESTIMATOR.estimate(few, reference)
    nan = anchor.points.copy()
    nan[PARAMS.min_points - 5 :] = np.nan  # NaN points are dropped before they are counted
    with pytest.raises(PoseInputError, match="observed points"):
        ESTIMATOR.estimate(dataclasses.replace(anchor, points=nan), reference)
    with pytest.raises(PoseInputError, match=r"must be \(N, 3\)"):
        ESTIMATOR.estimate(dataclasses.replace(anchor, points=anchor.points[:, :2]), reference)


def test_points_too_close_together_to_register_are_bad_input_not_a_silent_start_pose(mug, capfd):
    """Enough points, but in fewer voxels than small_gicp registers (it would print a warning and give back the
    start): bad input naming the voxels; and a small patch whose coarse cloud is that small still registers, on
    the fine cloud, without the warning."""
    mesh, reference = mug
    anchor = observe(mesh, upright(20))
    centre = anchor.points.mean(axis=0)
    clump = centre + (anchor.points[: PARAMS.min_points + 20] - centre) * 1e-3  # 50 points within a voxel or two
    with pytest.raises(PoseInputError, match="voxels"):
        ESTIMATOR.estimate(dataclasses.replace(anchor, points=clump), reference)
    near = np.linalg.norm(anchor.points - centre, axis=1) < 0.02  # a patch 4 cm across: few 8 mm voxels
    est = ESTIMATOR.estimate(dataclasses.replace(anchor, points=anchor.points[near]), reference,
                             prior=upright(20))
    assert est.pose.shape == (4, 4)
    assert "too small" not in capfd.readouterr().out


def perturbed(T: np.ndarray, deg: float, metres: float, rng) -> np.ndarray:
    axis, direction = rng.normal(size=3), rng.normal(size=3)
    P = T.copy()
    P[:3, :3] = Rotation.from_rotvec(np.radians(deg) * axis / np.linalg.norm(axis)).as_matrix() @ T[:3, :3]
    P[:3, 3] += metres * direction / np.linalg.norm(direction)
    return P


def test_refinement_from_a_prior_2_cm_and_10_degrees_off_converges_to_the_truth(meshes):
    """A box of three different sides (a cereal box): every DoF is fixed by its faces, so a local refinement
    from 2 cm and 10 degrees off, in eight seeded directions, ends at the truth."""
    mesh, path = meshes["box"]
    reference = from_mesh(path, symmetry="mirror")
    truth = pose(Rotation.from_euler("z", 40, degrees=True).as_matrix(), (0.01, -0.02, 0.1))
    anchor = observe(mesh, truth)
    rng = np.random.default_rng(5)
    for _ in range(8):
        prior = perturbed(truth, 10.0, 0.02, rng)
        est = ESTIMATOR.estimate(anchor, reference, prior=prior)
        assert est.hypotheses == 0
        assert np.linalg.norm(est.t - truth[:3, 3]) < 0.002
        assert rotation_deg(est.R, truth[:3, :3]) < 1.0


def test_refinement_of_the_mug_from_a_prior_off_in_its_tilt(mug):
    """The mug refined from 10 degrees of tilt and 5 mm off (a tracker's prediction after a jolt)."""
    mesh, reference = mug
    truth = upright(20)
    anchor = observe(mesh, truth)
    for axis in ([1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, -1.0, 0.0]):
        prior = truth.copy()
        prior[:3, :3] = Rotation.from_rotvec(np.radians(10) * np.array(axis) / np.linalg.norm(axis)).as_matrix() \
            @ truth[:3, :3]
        prior[:3, 3] += (0.003, -0.004, 0.0)
        est = ESTIMATOR.estimate(anchor, reference, prior=prior)
        assert np.linalg.norm(est.t - truth[:3, 3]) < 0.002
        assert rotation_deg(est.R, truth[:3, :3]) < 1.0


# -- from_mesh -------------------------------------------------------------------------------------------------
def test_from_mesh_of_a_missing_file(tmp_path):
    with pytest.raises(PoseInputError, match=r"mesh file .*nope\.ply does not exist"):
        from_mesh(tmp_path / "nope.ply")


def test_from_mesh_of_an_unreadable_file(tmp_path):
    bad = tmp_path / "bad.ply"
    bad.write_text("this is not a mesh\n")
    with pytest.raises(PoseInputError, match=r"cannot read mesh file .*bad\.ply"):
        from_mesh(bad)


def test_from_mesh_of_a_mesh_with_no_faces(tmp_path):
    cloud = tmp_path / "cloud.ply"
    trimesh.PointCloud(np.random.default_rng(0).random((20, 3))).export(cloud)
    with pytest.raises(PoseInputError, match=r"mesh file .*cloud\.ply has no faces"):
        from_mesh(cloud)


def test_from_mesh_samples_the_surface_in_the_files_frame(meshes):
    _, path = meshes["box"]
    ref = from_mesh(path, symmetry="mirror")
    assert ref.source == f"mesh:{path}" and ref.symmetry == "mirror" and ref.mesh is not None
    assert len(ref.points) == PARAMS.reference_points
    # every point on one of the box's faces
    on_face = np.isclose(np.abs(ref.points), [0.07, 0.025, 0.1], atol=1e-9).any(axis=1)
    assert on_face.all()
    assert ref.diameter == pytest.approx(np.linalg.norm([0.14, 0.05, 0.2]), rel=0.01)


def test_points_inside_another_piece_of_the_mesh_are_dropped(tmp_path):
    """Two overlapping boxes (a model made of convex pieces): no camera sees the faces inside the other box."""
    a = trimesh.creation.box(extents=(0.1, 0.1, 0.1))  # x, y, z in [-0.05, 0.05]
    b = trimesh.creation.box(extents=(0.1, 0.04, 0.04))
    b.apply_translation((0.06, 0.0, 0.0))  # x in [0.01, 0.11]: its left 4 cm inside a
    mesh = trimesh.util.concatenate([a, b])
    path = tmp_path / "two.ply"
    mesh.export(path)
    ref = from_mesh(path)

    def inside(p, lo, hi, margin=1e-3):
        return np.all((p > np.array(lo) + margin) & (p < np.array(hi) - margin), axis=1)

    in_a = inside(ref.points, (-0.05, -0.05, -0.05), (0.05, 0.05, 0.05))
    in_b = inside(ref.points, (0.01, -0.02, -0.02), (0.11, 0.02, 0.02))
    assert not in_a.any() and not in_b.any()
    # the filter is what did it: sampling the same surface without it puts points there
    raw, _ = trimesh.sample.sample_surface(trimesh.load(path, force="mesh", process=False), 2 * len(ref.points),
                                           seed=0)
    assert inside(raw, (-0.05, -0.05, -0.05), (0.05, 0.05, 0.05)).sum() > 20
    assert inside(raw, (0.01, -0.02, -0.02), (0.11, 0.02, 0.02)).sum() > 20
    # and the outside of both is still covered: the part of b that sticks out, a's faces outside b
    assert (ref.points[:, 0] > 0.06).sum() > 50 and (ref.points[:, 0] < -0.049).sum() > 50


# -- fused -------------------------------------------------------------------------------------------------
def test_two_views_with_known_poses_fuse_into_the_first_views_frame():
    """One side of a box seen in each view, the box moved between them. The fused reference's frame is the
    first view's (world axes, origin at its centroid): mapped by the first pose, it lies on the box where the
    box stood at the first view, both sides of it."""
    rng = np.random.default_rng(0)
    box = trimesh.creation.box(extents=(0.1, 0.06, 0.08))
    surface, _ = trimesh.sample.sample_surface(box, 6000, seed=1)
    near, far = surface[surface[:, 0] < -0.049], surface[surface[:, 0] > 0.049]  # its -x and +x faces
    G1 = pose(Rotation.from_euler("z", 10, degrees=True).as_matrix(), (0.3, 0.1, 0.04))
    G2 = pose(Rotation.from_euler("z", 190, degrees=True).as_matrix(), (0.25, 0.15, 0.04))  # turned round
    W1 = near @ G1[:3, :3].T + G1[:3, 3] + rng.normal(0, 5e-4, near.shape)
    W2 = far @ G2[:3, :3].T + G2[:3, 3] + rng.normal(0, 5e-4, far.shape)
    T1 = view_origin(W1)
    np.testing.assert_allclose(T1[:3, :3], np.eye(3))
    np.testing.assert_allclose(T1[:3, 3], W1.mean(axis=0))
    X = np.linalg.inv(G1) @ T1  # the reference's frame in the box's: fixed
    T2 = G2 @ X
    ref = fused([W1, W2], [T1, T2])
    assert ref.source == "fused:2" and ref.mesh is None
    at_first = ref.points @ T1[:3, :3].T + T1[:3, 3]
    truth_near = near @ G1[:3, :3].T + G1[:3, 3]
    truth_far = far @ G1[:3, :3].T + G1[:3, 3]  # where the far side was at the first view, unseen then
    d, _ = cKDTree(np.vstack([truth_near, truth_far])).query(at_first)
    assert d.max() < 0.004
    assert (cKDTree(truth_far).query(at_first)[0] < 0.003).sum() > 20  # the second view's side is in it
    assert (cKDTree(truth_near).query(at_first)[0] < 0.003).sum() > 20
    # voxel-downsampled to half the estimator's voxel: no two points closer than that grid allows
    assert len(ref.points) < len(W1) + len(W2)


def test_fused_without_poses_takes_the_object_as_still():
    pts = np.random.default_rng(0).normal(0.0, 0.02, (500, 3)) + (0.4, 0.0, 0.1)
    ref = fused([pts, pts + 1e-4])
    np.testing.assert_allclose(ref.points.mean(axis=0), 0.0, atol=0.002)
    with pytest.raises(PoseInputError, match="no observed points"):
        fused([np.empty((0, 3))])


# -- MeshRegistry ----------------------------------------------------------------------------------------
@pytest.fixture
def registry_file(tmp_path):
    """A Turtle file in its own folder registering an instance's mesh and two categories' (relative paths)."""
    folder = tmp_path / "cad"
    folder.mkdir()
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(folder / "mug0.ply")
    trimesh.creation.cylinder(radius=0.04, height=0.1).export(folder / "generic_mug.ply")
    trimesh.creation.cylinder(radius=0.035, height=0.25).export(folder / "bottle.ply")
    ttl = folder / "meshes.ttl"
    ttl.write_text(f"@prefix akb: <{AKB}> .\n"
                   'akb:mug0 akb:referenceMesh "mug0.ply" .\n'
                   'akb:Mug akb:referenceMesh "generic_mug.ply" .\n'
                   'akb:Bottle akb:referenceMesh "bottle.ply" .\n')
    return ttl


@pytest.fixture(scope="module")
def kb():
    return knowledge_graph()


def test_an_instances_own_mesh_wins_over_its_categorys(kb, registry_file):
    reg = MeshRegistry(kb, [registry_file])
    assert reg.mesh_for("mug0", AKB.Mug) == registry_file.parent / "mug0.ply"
    assert reg.mesh_for("mug1", AKB.Mug) == registry_file.parent / "generic_mug.ply"  # another mug: the category's


def test_a_subclass_with_no_mesh_inherits_its_superclasss(kb, registry_file):
    reg = MeshRegistry(kb, [registry_file])
    assert reg.mesh_for("winebottle0", AKB.WineBottle) == registry_file.parent / "bottle.ply"
    ref = reg.reference("winebottle0", AKB.WineBottle)
    assert ref.source == f"mesh:{registry_file.parent / 'bottle.ply'}"
    assert ref.symmetry == "rotational"  # as the knowledge says of bottles


def test_a_relative_path_resolves_against_the_turtle_files_folder(kb, registry_file, tmp_path, monkeypatch):
    """The Turtle file named relative to the working folder, its mesh relative to itself: the mesh is found
    (an absolute path) from any working folder afterwards."""
    monkeypatch.chdir(tmp_path)
    reg = MeshRegistry(kb, ["cad/meshes.ttl"])
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    path = reg.mesh_for("mug0", None)
    assert path.is_absolute() and path == (registry_file.parent / "mug0.ply").resolve() and path.is_file()
    assert reg.reference("mug0", AKB.Mug).symmetry == "none"


def test_an_unregistered_object_raises_listing_what_is_registered(kb, registry_file):
    reg = MeshRegistry(kb, [registry_file])
    assert reg.mesh_for("cup0", AKB.Cup) is None
    with pytest.raises(PoseInputError, match=r"no mesh registered for cup0 .*registered: Bottle, Mug, mug0\)"):
        reg.reference("cup0", AKB.Cup)
    with pytest.raises(PoseInputError, match="registered: none"):
        MeshRegistry(kb).reference("cup0", AKB.Cup)


def test_an_unreadable_registry_is_bad_input(kb, tmp_path):
    bad = tmp_path / "bad.ttl"
    bad.write_text("this is not turtle .")
    with pytest.raises(PoseInputError, match=r"cannot read mesh registry .*bad\.ttl"):
        MeshRegistry(kb, [bad])
