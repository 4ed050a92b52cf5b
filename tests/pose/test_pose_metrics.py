"""Pose-error metrics against cases computed by hand (BOP / FoundationPose definitions)."""

import math

import numpy as np
import pytest

from affordkb.pose import metrics
from affordkb.pose.metrics import add, add_01d, adds, ar, ar_mean, auc, mspd, mssd, symmetries, vsd

I3 = np.eye(3)
ZERO = np.zeros(3)


def rot_z(deg: float) -> np.ndarray:
    a = math.radians(deg)
    return np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])


def cylinder_points(radius=0.05, height=0.1, sections=36) -> np.ndarray:
    """Two rings of points on a cylinder about z: every point at the same distance from the axis."""
    a = np.arange(sections) * 2 * np.pi / sections
    ring = np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros(sections)], axis=1)
    return np.concatenate([ring + [0, 0, -height / 2], ring + [0, 0, height / 2]])


BOX = np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.05, 0.05) for z in (-0.02, 0.02)])


# --- ADD / ADD-S ---------------------------------------------------------------------------------------------
def test_add_of_a_pure_translation_is_its_length():
    t = np.array([0.03, -0.04, 0.0])  # |t| = 0.05
    assert add(I3, t, I3, ZERO, BOX) == pytest.approx(0.05)
    assert adds(I3, ZERO, I3, ZERO, BOX) == 0.0


def test_adds_forgives_a_rotation_about_a_cylinders_axis_add_does_not():
    pts = cylinder_points(radius=0.05, sections=36)
    R = rot_z(90.0)  # 9 sections: every point lands on another point
    assert adds(R, ZERO, I3, ZERO, pts) == pytest.approx(0.0, abs=1e-12)
    # Every point moves along a chord 2 r sin(45 deg).
    assert add(R, ZERO, I3, ZERO, pts) == pytest.approx(2 * 0.05 * math.sin(math.radians(45)))


@pytest.mark.parametrize("fn", [add, adds])
def test_point_metrics_name_bad_shapes(fn):
    with pytest.raises(ValueError, match=r"R must be a 3x3 rotation, got shape \(2, 2\)"):
        fn(np.eye(2), ZERO, I3, ZERO, BOX)
    with pytest.raises(ValueError, match=r"t_gt must be a 3-vector, got shape \(4,\)"):
        fn(I3, ZERO, I3, np.zeros(4), BOX)
    with pytest.raises(ValueError, match=r"pts must be an Nx3 array .* got shape \(8, 2\)"):
        fn(I3, ZERO, I3, ZERO, BOX[:, :2])


def test_translations_as_bop_columns_are_accepted():
    assert add(I3, np.array([[0.0], [0.0], [0.02]]), I3, ZERO, BOX) == pytest.approx(0.02)


# --- AUC / ADD-0.1d ------------------------------------------------------------------------------------------
def test_auc_of_perfect_estimates_is_one_and_of_errors_beyond_max_is_zero():
    assert auc(np.zeros(10)) == pytest.approx(1.0)
    assert auc([0.2, 0.15, 0.1001]) == 0.0


def test_auc_two_errors_by_hand():
    """Errors 0 and 0.0505: accuracy 0.5 at thresholds 0..0.050, 1 from 0.051 on (1 mm grid, trapezoids):
    0.5 * 0.050 + (0.5 + 1) / 2 * 0.001 + 1 * 0.049 = 0.07475, over 0.1 -> 0.7475."""
    assert auc([0.0, 0.0505]) == pytest.approx(0.7475)


def test_auc_of_uniform_errors_matches_the_continuous_area():
    """Errors uniform on [0, 0.2]: accuracy x / 0.2 up to 0.1, area 0.1^2 / 0.4 = 0.025, normalised 0.25."""
    errors = (np.arange(1000) + 0.25) * 0.0002
    assert auc(errors) == pytest.approx(0.25, abs=1e-3)


def test_auc_counts_lost_estimates_as_failures():
    assert auc([0.0, np.inf]) == pytest.approx(0.5)
    assert auc([0.0, np.nan]) == pytest.approx(0.5)


def test_auc_grid_includes_max_val():
    """An error exactly at max_val counts at the last threshold (FoundationPose: arange(0, max + step, step))."""
    assert auc([0.1], max_val=0.1, step=0.05) == pytest.approx(0.25)  # trapezoid of (0, 0, 1) over 0.1


def test_auc_rejects_empty_and_bad_grids():
    with pytest.raises(ValueError, match="errors"):
        auc([])
    with pytest.raises(ValueError, match="step must divide max_val"):
        auc([0.0], max_val=0.1, step=0.03)


def test_add_01d_is_the_share_below_a_tenth_of_the_diameter():
    assert add_01d([0.001, 0.009, 0.011, np.inf], diameter=0.1) == pytest.approx(0.5)
    assert add_01d([0.1], diameter=1.0) == 0.0  # strictly below, as BOP's correctness test
    with pytest.raises(ValueError, match="diameter"):
        add_01d([0.0], diameter=0.0)


# --- Symmetries, MSSD, MSPD ----------------------------------------------------------------------------------
def test_symmetries_sets():
    assert len(symmetries("none")) == 1 and np.allclose(symmetries("none")[0], np.eye(4))
    rot = symmetries("rotational", step_deg=10.0)
    assert len(rot) == 36 and np.allclose(rot[0], np.eye(4))
    assert np.allclose(rot[9][:3, :3], rot_z(90.0))
    assert len(symmetries("rotational", step_deg=7.0)) == 52  # ceil(360 / 7): no step above 7 degrees
    mirror = symmetries("mirror", axis=(1.0, 0.0, 0.0))
    assert len(mirror) == 2 and np.allclose(mirror[1][:3, :3], np.diag([1.0, -1.0, -1.0]))
    for s in rot + mirror:
        assert np.allclose(s[:3, :3] @ s[:3, :3].T, np.eye(3)) and np.allclose(s[:3, 3], 0.0)


def test_symmetries_reject_unknown_kinds_naming_the_kinds():
    with pytest.raises(ValueError, match="none, rotational, mirror"):
        symmetries("helical")
    with pytest.raises(ValueError, match="axis"):
        symmetries("mirror", axis=(0.0, 0.0, 0.0))


def test_mssd_is_zero_when_a_symmetry_maps_the_estimate_onto_the_truth():
    R_gt, t_gt = rot_z(30.0), np.array([0.1, 0.2, 0.8])
    R = R_gt @ rot_z(180.0)  # the box turned half way about its own z axis
    assert mssd(R, t_gt, R_gt, t_gt, BOX, symmetries("mirror")) == pytest.approx(0.0, abs=1e-12)
    # Without the symmetry: the worst corner moves through the diameter of its circle about z.
    assert mssd(R, t_gt, R_gt, t_gt, BOX, symmetries("none")) == pytest.approx(2 * math.hypot(0.1, 0.05))


def test_mssd_is_the_maximum_not_the_mean():
    pts = np.array([[0.0, 0, 0], [0.1, 0, 0]])
    assert mssd(rot_z(90.0), ZERO, I3, ZERO, pts, [np.eye(4)]) == pytest.approx(0.1 * math.sqrt(2))


def test_mspd_of_a_translation_along_the_optical_axis():
    """Truth at 1 m, estimate at 2 m: a point 0.1 m off the axis projects at f * 0.1 / z from the centre,
    so it moves f * (0.1 - 0.05); the largest such move is with the larger focal length."""
    K = np.array([[600.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, 1.0]])
    pts = np.array([[0.1, 0, 0], [-0.1, 0, 0], [0, 0.1, 0], [0, -0.1, 0]])
    err = mspd(I3, np.array([0, 0, 2.0]), I3, np.array([0, 0, 1.0]), pts, K, symmetries("none"))
    assert err == pytest.approx(600.0 * 0.05)


def test_mspd_uses_symmetries_and_checks_shapes():
    K = np.array([[500.0, 0, 320], [0, 500.0, 240], [0, 0, 1]])
    t = np.array([0.0, 0.0, 1.0])
    R = rot_z(180.0)
    assert mspd(R, t, I3, t, BOX, K, symmetries("mirror")) == pytest.approx(0.0, abs=1e-9)
    assert mspd(R, t, I3, t, BOX, K, symmetries("none")) > 50.0
    with pytest.raises(ValueError, match=r"K must be a 3x3 intrinsics matrix, got shape \(3, 4\)"):
        mspd(R, t, I3, t, BOX, np.zeros((3, 4)), symmetries("none"))
    with pytest.raises(ValueError, match=r"syms\[1\] must be a 4x4 transformation, got shape \(3, 3\)"):
        mssd(R, t, I3, t, BOX, [np.eye(4), np.eye(3)])
    with pytest.raises(ValueError, match="identity"):
        mssd(R, t, I3, t, BOX, [])


# --- VSD -----------------------------------------------------------------------------------------------------
def depth_block(shape, rows, cols, value) -> np.ndarray:
    d = np.zeros(shape)
    d[rows, cols] = value
    return d


def test_vsd_of_identical_depth_images_is_zero():
    d = depth_block((8, 8), slice(2, 6), slice(2, 6), 1.0)
    errs = vsd(d, d, d, diameter=0.1)
    assert errs.shape == (10,) and np.all(errs == 0.0)


def test_vsd_of_disjoint_surfaces_is_one():
    gt = depth_block((8, 8), slice(0, 4), slice(0, 8), 1.0)
    est = depth_block((8, 8), slice(4, 8), slice(0, 8), 1.0)
    assert np.all(vsd(est, gt, gt, diameter=0.1) == 1.0)


def test_vsd_of_nothing_visible_is_one():
    empty = np.zeros((4, 4))
    assert np.all(vsd(empty, empty, empty, diameter=0.1) == 1.0)


def test_vsd_half_overlap_by_hand():
    """gt covers columns 0-1, est columns 1-2 of one row, same depth: union 3 pixels, 1 aligned -> 2/3.
    The estimate's column 2 has no scene depth, which BOP 2019 counts as visible."""
    gt = depth_block((1, 4), 0, slice(0, 2), 1.0)
    est = depth_block((1, 4), 0, slice(1, 3), 1.0)
    assert np.allclose(vsd(est, gt, gt, diameter=0.1), 2 / 3)


def test_vsd_step_cost_per_tau():
    """Estimate 12 mm behind the truth on the same pixels, diameter 0.1 m: distance 0.12 diameters, within the
    15 mm visibility tolerance, so it is misaligned for tau 0.05 and 0.10 and aligned from 0.15 on."""
    gt = depth_block((4, 4), slice(0, 4), slice(0, 4), 1.0)
    errs = vsd(gt + 0.012, gt, gt, diameter=0.1)
    assert np.allclose(errs, [1, 1] + [0] * 8)


def test_vsd_estimate_hidden_behind_the_observed_object_still_counts():
    """Estimate 32 mm behind the observed truth: the test image alone would hide it, but where the truth is
    visible and the estimate has a surface BOP counts the estimate visible, so its distance is scored."""
    gt = depth_block((4, 4), slice(0, 4), slice(0, 4), 1.0)
    errs = vsd(gt + 0.032, gt, gt, diameter=0.1)
    assert np.allclose(errs, [1] * 6 + [0] * 4)  # 0.32 diameters: misaligned for tau <= 0.30


def test_vsd_ignores_what_an_occluder_hides():
    """The right half of the object is behind an occluder 20 cm nearer: neither pose is visible there, and the
    estimate matches the truth where it is seen."""
    gt = depth_block((4, 4), slice(0, 4), slice(0, 4), 1.0)
    test = gt.copy()
    test[:, 2:] = 0.8
    assert np.all(vsd(gt, gt, test, diameter=0.1) == 0.0)
    est = gt.copy()
    est[:, 2:] = 1.3  # wrong only where nobody can see it
    assert np.all(vsd(est, gt, test, diameter=0.1) == 0.0)


def test_vsd_with_intrinsics_compares_distances():
    """An offset of 9 mm in depth is 9 mm * sqrt(1 + x^2 + y^2) in distance from the camera centre. The pixel
    centre (0.5, 0.5) is 1.5 focal lengths right of the axis: 9 * sqrt(3.25) = 16.2 mm = 0.162 diameters,
    misaligned for tau 0.05 .. 0.15; compared as depths, 0.09 diameters, misaligned for tau 0.05 only."""
    K = np.array([[1.0, 0.0, -1.0], [0.0, 1.0, 0.5], [0.0, 0.0, 1.0]])  # pixel (0, 0): x = 1.5, y = 0
    gt = np.ones((1, 1))
    est = gt + 0.009
    assert np.allclose(vsd(est, gt, gt, diameter=0.1), [1] + [0] * 9)
    assert np.allclose(vsd(est, gt, gt, diameter=0.1, K=K), [1, 1, 1] + [0] * 7)


def test_vsd_checks_shapes_and_arguments():
    d = np.ones((4, 4))
    with pytest.raises(ValueError, match=r"depth_est must be shape \(4, 4\), got shape \(4, 5\)"):
        vsd(np.ones((4, 5)), d, d, diameter=0.1)
    with pytest.raises(ValueError, match=r"depth_gt must be a 2-D image, got shape \(4,\)"):
        vsd(d, np.ones(4), d, diameter=0.1)
    with pytest.raises(ValueError, match="diameter"):
        vsd(d, d, d, diameter=-1.0)


# --- AR ------------------------------------------------------------------------------------------------------
def test_ar_of_a_perfect_estimate_is_one():
    scores = ar(np.zeros(10), 0.0, 0.0, diameter=0.1, image_width=640)
    assert scores == {"ar_vsd": 1.0, "ar_mssd": 1.0, "ar_mspd": 1.0, "ar": 1.0}


def test_ar_of_a_lost_estimate_is_zero():
    scores = ar(np.ones(10), np.inf, np.nan, diameter=0.1, image_width=640)
    assert scores == {"ar_vsd": 0.0, "ar_mssd": 0.0, "ar_mspd": 0.0, "ar": 0.0}


def test_ar_by_hand():
    """MSSD 0.012 m of a 0.1 m object = 0.12 diameters: below 8 of the 10 thresholds (0.15 .. 0.5).
    MSPD 12 px at 640 px: below 8 of 5 .. 50 (15 .. 50); at 1280 px it counts as 6 px: below 9.
    VSD 0.22 for every tau: below 6 of the 10 thetas (0.25 .. 0.5)."""
    scores = ar(np.full(10, 0.22), 0.012, 12.0, diameter=0.1, image_width=640)
    assert scores["ar_mssd"] == pytest.approx(0.8)
    assert scores["ar_mspd"] == pytest.approx(0.8)
    assert scores["ar_vsd"] == pytest.approx(0.6)
    assert scores["ar"] == pytest.approx((0.8 + 0.8 + 0.6) / 3)
    assert ar(np.full(10, 0.22), 0.012, 12.0, diameter=0.1, image_width=1280)["ar_mspd"] == pytest.approx(0.9)


def test_ar_vsd_averages_over_tau_and_theta():
    """Half the taus give 0 (always correct), half 1 (never correct): 0.5."""
    assert ar([0.0] * 5 + [1.0] * 5, 0.0, 0.0, 0.1, 640)["ar_vsd"] == pytest.approx(0.5)


def test_ar_mean_averages_key_by_key():
    good = ar(np.zeros(10), 0.0, 0.0, 0.1, 640)
    lost = ar(np.ones(10), np.inf, np.inf, 0.1, 640)
    assert ar_mean([good, lost, good, good]) == {"ar_vsd": 0.75, "ar_mssd": 0.75, "ar_mspd": 0.75, "ar": 0.75}
    with pytest.raises(ValueError):
        ar_mean([])
    with pytest.raises(ValueError, match="lacks ar_mspd"):
        ar_mean([{"ar_vsd": 1.0, "ar_mssd": 1.0, "ar": 1.0}])


def test_bop_constants():
    assert np.allclose(metrics.VSD_TAUS, np.arange(0.05, 0.51, 0.05))
    assert np.allclose(metrics.MSSD_THRESHOLDS, np.arange(0.05, 0.51, 0.05))
    assert np.allclose(metrics.MSPD_THRESHOLDS_PX, np.arange(5, 51, 5))
