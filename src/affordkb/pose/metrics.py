"""Pose-error metrics as BOP and FoundationPose define them, so our numbers compare with published ones.

Definitions follow bop_toolkit's ``pose_error.py``, ``visibility.py`` and ``eval_bop19_pose.py`` (Hodaň et al.,
"BOP: Benchmark for 6D Object Pose Estimation", ECCV 2018; BOP Challenge 2019/2020) and FoundationPose's
``compute_auc_sklearn`` (Wen et al., CVPR 2024). Units are metres and pixels; ``R`` is a 3x3 rotation, ``t`` a
3-vector, ``pts`` an Nx3 array of model points in the object frame; poses map object to camera where a camera
is involved (MSPD, VSD).

- ADD / ADD-S (Hinterstoisser et al., ACCV 2012): mean distance of corresponding / nearest points.
- ADD(-S) AUC (PoseCNN, FoundationPose): area under accuracy-vs-threshold up to 0.1 m, see :func:`auc`.
- MSSD / MSPD (BOP 2019): maximum 3D / 2D point distance, minimised over the object's symmetries.
- VSD (BOP 2019, "step" cost): the share of the visible surface that is misaligned, see :func:`vsd`.
- AR (BOP 2019): average recall over BOP's grid of correctness thresholds, see :func:`ar`.

A lost estimate is given as an infinite (or NaN) error; every score counts it as a failure.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
from scipy.spatial import cKDTree

# --- Published constants -------------------------------------------------------------------------------------
# ADD-0.1d: an estimate is correct when its ADD(-S) is below 10 % of the object's diameter (Hinterstoisser et
# al., ACCV 2012, k_m = 0.1; the LINEMOD convention FoundationPose reports).
ADD_DIAMETER_FRACTION = 0.1
# ADD(-S) AUC: thresholds from 0 to 0.1 m in 1 mm steps (PoseCNN's YCB-Video protocol, FoundationPose's
# compute_auc_sklearn(errs, max_val=0.1, step=0.001)).
AUC_MAX_M = 0.1
AUC_STEP_M = 0.001
# BOP 2019 VSD: visibility tolerance delta = 15 mm (bop_toolkit eval_bop19_pose.py, all datasets but ITODD's
# 5 mm); misalignment tolerances tau = 0.05:0.05:0.5 of the diameter; correctness thresholds theta = 0.05:0.05:0.5.
VSD_DELTA_M = 0.015
VSD_TAUS = np.linspace(0.05, 0.5, 10)
VSD_THETAS = np.linspace(0.05, 0.5, 10)
# BOP 2019 MSSD: correctness thresholds 0.05:0.05:0.5 of the object's diameter.
MSSD_THRESHOLDS = np.linspace(0.05, 0.5, 10)
# BOP 2019 MSPD: correctness thresholds 5:5:50 px for an image 640 px wide; errors are scaled by
# 640 / image_width first (bop_toolkit eval_calc_scores.py, "normalized_by_im_width").
MSPD_THRESHOLDS_PX = np.arange(5.0, 51.0, 5.0)
MSPD_REFERENCE_WIDTH_PX = 640.0

SYMMETRY_KINDS = ("none", "rotational", "mirror")


# --- Input checks --------------------------------------------------------------------------------------------
def _rotation(name: str, value) -> np.ndarray:
    r = np.asarray(value, dtype=float)
    if r.shape != (3, 3):
        raise ValueError(f"{name} must be a 3x3 rotation, got shape {r.shape}")
    return r


def _translation(name: str, value) -> np.ndarray:
    """A 3-vector; BOP passes 3x1 columns, so (3, 1) and (1, 3) are accepted too."""
    t = np.asarray(value, dtype=float)
    if t.size != 3 or t.ndim > 2:
        raise ValueError(f"{name} must be a 3-vector, got shape {t.shape}")
    return t.reshape(3)


def _points(value) -> np.ndarray:
    p = np.asarray(value, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] == 0:
        raise ValueError(f"pts must be an Nx3 array with N >= 1, got shape {p.shape}")
    return p


def _intrinsics(value) -> np.ndarray:
    k = np.asarray(value, dtype=float)
    if k.shape != (3, 3):
        raise ValueError(f"K must be a 3x3 intrinsics matrix, got shape {k.shape}")
    return k


def _symmetries(value) -> list[np.ndarray]:
    syms = [np.asarray(s, dtype=float) for s in value]
    if not syms:
        raise ValueError("syms must hold at least the identity")
    for i, s in enumerate(syms):
        if s.shape != (4, 4):
            raise ValueError(f"syms[{i}] must be a 4x4 transformation, got shape {s.shape}")
    return syms


def _positive(name: str, value) -> float:
    v = float(value)
    if not np.isfinite(v) or v <= 0:
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    return v


def _errors(value) -> np.ndarray:
    """A 1-D array of errors with NaN (an estimate that was lost) turned into +inf, so it fails every test."""
    e = np.asarray(value, dtype=float)
    if e.ndim == 0:
        e = e.reshape(1)
    if e.ndim != 1 or e.size == 0:
        raise ValueError(f"errors must be a non-empty 1-D array, got shape {e.shape}")
    e = np.where(np.isnan(e), np.inf, e)
    if np.any(e < 0):
        raise ValueError("errors must be non-negative")
    return e


def _transform(pts: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    return pts @ R.T + t


def _project(pts: np.ndarray, K: np.ndarray, R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Image coordinates (N, 2) of object points under the object-to-camera pose (R, t)."""
    p = _transform(pts, R, t) @ K.T
    return p[:, :2] / p[:, 2:3]


# --- Point-distance errors -----------------------------------------------------------------------------------
def add(R, t, R_gt, t_gt, pts) -> float:
    """ADD: the mean distance between each model point under the estimate and the same point under the truth.

    For objects without indistinguishable views; a symmetric object's correct-looking estimate can score badly.
    """
    pts = _points(pts)
    est = _transform(pts, _rotation("R", R), _translation("t", t))
    gt = _transform(pts, _rotation("R_gt", R_gt), _translation("t_gt", t_gt))
    return float(np.linalg.norm(est - gt, axis=1).mean())


def adds(R, t, R_gt, t_gt, pts) -> float:
    """ADD-S (BOP's "ADI"): for each ground-truth point the distance to the nearest estimated point, averaged.

    Correspondence by proximity, so a rotation that maps the object's surface onto itself costs nothing.
    """
    pts = _points(pts)
    est = _transform(pts, _rotation("R", R), _translation("t", t))
    gt = _transform(pts, _rotation("R_gt", R_gt), _translation("t_gt", t_gt))
    dists, _ = cKDTree(est).query(gt, k=1)
    return float(np.mean(dists))


def mssd(R, t, R_gt, t_gt, pts, syms) -> float:
    """MSSD (BOP 2019): the largest 3D point distance, minimised over the ground truth's symmetric copies.

    The maximum, not the mean, because a robot grasping the object cares about the worst point; the minimum
    over ``syms`` (4x4 object-frame symmetries, identity included) forgives what no sensor can tell apart.
    """
    pts = _points(pts)
    R, t = _rotation("R", R), _translation("t", t)
    R_gt, t_gt = _rotation("R_gt", R_gt), _translation("t_gt", t_gt)
    syms = _symmetries(syms)
    est = _transform(pts, R, t)
    errs = []  # one per symmetric copy of the truth, T_gt @ S (bop_toolkit: R_gt S_R, R_gt S_t + t_gt)
    for s in syms:
        gt = _transform(pts, R_gt @ s[:3, :3], R_gt @ s[:3, 3] + t_gt)
        errs.append(np.linalg.norm(est - gt, axis=1).max())
    return float(min(errs))


def mspd(R, t, R_gt, t_gt, pts, K, syms) -> float:
    """MSPD (BOP 2019): the largest 2D distance in pixels between projected points, minimised over symmetries.

    Poses are object-to-camera; ``K`` is the 3x3 intrinsics. It scores what an RGB-only method can see: an error
    along the optical axis costs only as much as it changes the projection.
    """
    pts = _points(pts)
    K = _intrinsics(K)
    R, t = _rotation("R", R), _translation("t", t)
    R_gt, t_gt = _rotation("R_gt", R_gt), _translation("t_gt", t_gt)
    syms = _symmetries(syms)
    est = _project(pts, K, R, t)
    errs = []
    for s in syms:
        gt = _project(pts, K, R_gt @ s[:3, :3], R_gt @ s[:3, 3] + t_gt)
        errs.append(np.linalg.norm(est - gt, axis=1).max())
    return float(min(errs))


# --- Scores over many estimates ------------------------------------------------------------------------------
def _threshold_grid(max_val: float, step: float) -> np.ndarray:
    """0, step, ..., max_val inclusive; built from an integer count so float steps add no extra point."""
    n = int(round(max_val / step))
    if n < 1 or abs(n * step - max_val) > 1e-9 * max_val:
        raise ValueError(f"step must divide max_val, got max_val={max_val!r}, step={step!r}")
    return np.arange(n + 1) * step


def auc(errors, max_val: float = AUC_MAX_M, step: float = AUC_STEP_M) -> float:
    """Area under the accuracy-vs-threshold curve for thresholds 0..max_val, normalised to 1 (ADD(-S) AUC).

    Convention: FoundationPose's ``compute_auc_sklearn``: thresholds ``0, step, ..., max_val`` *inclusive* (its
    ``np.arange(0, max_val + step, step)``, 101 points for the defaults), accuracy at a threshold x is the share
    of errors ``<= x``, the curve is integrated by the trapezoidal rule (``sklearn.metrics.auc``) and divided by
    ``max_val``. We follow it rather than ``np.arange(0, max_val, step)``, which stops a step short of max_val and
    so does not span the range it is normalised by, and rather than PoseCNN's MATLAB ``VOCap``, which sums
    ``(d_i - d_{i-1}) * i / n`` over the sorted errors: the upper step of the curve, so a single error of 0.05 m
    scores 1.0 there but 0.5 here. FoundationPose's numbers are the ones we compare with; on its YCB-Video sample
    sizes the two differ by well under a point. Infinite or NaN errors (a lost estimate) count as failures.
    """
    errs = np.sort(_errors(errors))
    max_val, step = _positive("max_val", max_val), _positive("step", step)
    thresholds = _threshold_grid(max_val, step)
    accuracy = np.searchsorted(errs, thresholds, side="right") / errs.size
    area = np.sum((accuracy[1:] + accuracy[:-1]) * np.diff(thresholds)) / 2.0
    return float(area / max_val)


def add_01d(errors, diameter) -> float:
    """ADD-0.1d: the share of ADD(-S) errors below 10 % of the object's diameter (lost estimates fail)."""
    errs = _errors(errors)
    return float(np.mean(errs < ADD_DIAMETER_FRACTION * _positive("diameter", diameter)))


# --- Symmetries ----------------------------------------------------------------------------------------------
def _axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """4x4 rotation by ``angle`` (radians) about the unit ``axis`` through the origin (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)
    return T


def symmetries(kind: str, axis=(0.0, 0.0, 1.0), step_deg: float = 10.0) -> list[np.ndarray]:
    """The discrete set of an object's symmetry transformations (4x4, object frame, identity first).

    - ``"none"``: only the identity.
    - ``"rotational"``: a continuous symmetry about ``axis`` through the object origin, sampled as BOP does
      (misc.get_symmetry_transformations): n = ceil(360 / step_deg) equal steps, so no step exceeds step_deg.
    - ``"mirror"``: the identity and the 180-degree rotation about ``axis`` (a two-fold symmetry).
    """
    if kind not in SYMMETRY_KINDS:
        raise ValueError(f"unknown symmetry kind {kind!r}; kinds: {', '.join(SYMMETRY_KINDS)}")
    a = np.asarray(axis, dtype=float)
    if a.shape != (3,):
        raise ValueError(f"axis must be a 3-vector, got shape {a.shape}")
    norm = np.linalg.norm(a)
    if not np.isfinite(norm) or norm == 0:
        raise ValueError(f"axis must be a non-zero finite vector, got {a.tolist()}")
    a = a / norm
    if kind == "none":
        return [np.eye(4)]
    if kind == "mirror":
        return [np.eye(4), _axis_rotation(a, np.pi)]
    n = int(np.ceil(360.0 / _positive("step_deg", step_deg) - 1e-9))
    return [np.eye(4)] + [_axis_rotation(a, 2.0 * np.pi * i / n) for i in range(1, n)]


# --- Visible Surface Discrepancy -----------------------------------------------------------------------------
def _depth(name: str, value, shape: tuple[int, ...] | None) -> np.ndarray:
    """A 2-D depth image in metres; non-finite pixels are "no depth" (0), as a sensor's holes are."""
    d = np.asarray(value, dtype=float)
    if d.ndim != 2 or (shape is not None and d.shape != shape):
        want = "a 2-D image" if shape is None else f"shape {shape}"
        raise ValueError(f"{name} must be {want}, got shape {d.shape}")
    return np.where(np.isfinite(d), d, 0.0)


def _distance_image(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Depth along the optical axis -> distance from the camera centre (bop_toolkit depth_im_to_dist_im).

    Pixel centres at +0.5, as the repository's back-projection has them.
    """
    h, w = depth.shape
    x = (np.arange(w) + 0.5 - K[0, 2]) / K[0, 0]
    y = (np.arange(h) + 0.5 - K[1, 2]) / K[1, 1]
    return depth * np.sqrt(1.0 + x[None, :] ** 2 + y[:, None] ** 2)


def _visible(d_test: np.ndarray, d_model: np.ndarray, delta: float) -> np.ndarray:
    """BOP 2019 visibility: the model has a surface here, not behind the scene by more than delta, or the scene
    has no depth here (BOP 2019 counts missing depth as visible, so shiny objects can be scored)."""
    return (d_model > 0) & ((d_model - d_test <= delta) | (d_test == 0))


def vsd(depth_est, depth_gt, depth_test, diameter, delta: float = VSD_DELTA_M, taus=VSD_TAUS, K=None) -> np.ndarray:
    """Visible Surface Discrepancy (BOP 2019, "step" cost), one error in [0, 1] for each tau.

    ``depth_est`` and ``depth_gt`` are the model rendered in the estimated and the true pose, ``depth_test`` the
    observed scene (metres, 0 = no depth). Visibility as bop_toolkit's ``visibility.py`` in mode "bop19":

    - visib_gt: where the true model is not behind the scene by more than ``delta`` (or the scene has no depth);
    - visib_est: the same test for the estimate, *or* where the estimate has a surface and visib_gt holds. The
      second term (Hodaň et al., ECCVW 2016, eq. 14) makes an estimate lying behind the observed object count
      as visible there and so misaligned; the test image alone would hide it.

    A pixel is misaligned when both are visible and their distance differs by tau x diameter or more (taus are
    fractions of the diameter, BOP's "normalized_by_diameter"); pixels visible in one only are misaligned too.
    The error is misaligned / union, 1 when nothing is visible. BOP compares *distances* from the camera
    centre; pass the intrinsics ``K`` to do the same, else depths along the axis are compared (identical on the
    optical axis, within 1 - cos of the ray's angle off it).
    """
    depth_gt = _depth("depth_gt", depth_gt, None)
    depth_est = _depth("depth_est", depth_est, depth_gt.shape)
    depth_test = _depth("depth_test", depth_test, depth_gt.shape)
    diameter = _positive("diameter", diameter)
    delta = float(delta)
    if not np.isfinite(delta) or delta < 0:
        raise ValueError(f"delta must be a non-negative number, got {delta!r}")
    taus = np.atleast_1d(np.asarray(taus, dtype=float))
    if taus.ndim != 1 or taus.size == 0 or np.any(taus <= 0):
        raise ValueError(f"taus must be a non-empty 1-D array of positive fractions, got shape {taus.shape}")
    if K is not None:
        K = _intrinsics(K)
        depth_est, depth_gt, depth_test = (_distance_image(d, K) for d in (depth_est, depth_gt, depth_test))

    visib_gt = _visible(depth_test, depth_gt, delta)
    visib_est = _visible(depth_test, depth_est, delta) | (visib_gt & (depth_est > 0))
    inter = visib_gt & visib_est
    union_count = int(np.count_nonzero(visib_gt | visib_est))
    if union_count == 0:
        return np.ones(taus.size)
    only_one = union_count - int(np.count_nonzero(inter))
    dists = np.abs(depth_gt[inter] - depth_est[inter]) / diameter
    misaligned = (dists[None, :] >= taus[:, None]).sum(axis=1)
    return (misaligned + only_one) / union_count


# --- Average Recall ------------------------------------------------------------------------------------------
def _recall(error: np.ndarray, thresholds: np.ndarray) -> float:
    """The share of (error, threshold) pairs with error strictly below the threshold (bop_toolkit
    pose_matching: ``error < threshold``); NaN compares false, so a lost estimate is never correct."""
    return float(np.mean(error[..., None] < thresholds))


def ar(vsd_errors, mssd_error, mspd_error, diameter, image_width) -> dict[str, float]:
    """BOP 2019 Average Recall of one estimate against its ground truth.

    - ``ar_vsd``: the share of (tau, theta) pairs with VSD error < theta, theta = 0.05:0.05:0.5; ``vsd_errors``
      holds one error per tau (as :func:`vsd` returns for BOP's taus);
    - ``ar_mssd``: the share of thresholds 0.05:0.05:0.5 x diameter the MSSD is below;
    - ``ar_mspd``: the share of thresholds 5:5:50 px the MSPD x 640 / image_width is below;
    - ``ar``: their mean (BOP's "bop19_average_recall").

    Recall is linear in the estimates, so :func:`ar_mean` of these dicts is BOP's score over a data set, given
    one dict per ground-truth instance (a missed instance: infinite errors).
    """
    v = np.atleast_1d(np.asarray(vsd_errors, dtype=float))
    if v.ndim != 1 or v.size == 0:
        raise ValueError(f"vsd_errors must be a non-empty 1-D array (one per tau), got shape {v.shape}")
    diameter = _positive("diameter", diameter)
    scale = MSPD_REFERENCE_WIDTH_PX / _positive("image_width", image_width)
    scores = {
        "ar_vsd": _recall(v, VSD_THETAS),
        "ar_mssd": _recall(np.asarray(float(mssd_error)) / diameter, MSSD_THRESHOLDS),
        "ar_mspd": _recall(np.asarray(float(mspd_error)) * scale, MSPD_THRESHOLDS_PX),
    }
    scores["ar"] = float(np.mean(list(scores.values())))
    return scores


def ar_mean(results: Iterable[dict[str, float]]) -> dict[str, float]:
    """The mean of per-estimate :func:`ar` dicts, key by key: BOP's average recall over many estimates."""
    rows: Sequence[dict[str, float]] = list(results)
    if not rows:
        raise ValueError("ar_mean needs at least one result")
    keys = ("ar_vsd", "ar_mssd", "ar_mspd", "ar")
    for i, row in enumerate(rows):
        missing = [k for k in keys if k not in row]
        if missing:
            raise ValueError(f"results[{i}] lacks {', '.join(missing)}")
    return {k: float(np.mean([row[k] for row in rows])) for k in keys}
