"""The pose tracker (pose/track.py): an error-state Kalman filter on SO(3) x R^3 with constant velocity.

Measurements are truth perturbed by noise drawn from the covariance they are reported with (seeded), in the
estimator's convention: R_meas = Exp(n_r) R, t_meas = t + n_t.
"""

from __future__ import annotations

import copy
import dataclasses
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from affordkb.params_file import ParamsError
from affordkb.pose.params import PARAMS_FILE, load_pose_params, pose_params
from affordkb.pose.track import Correction, PoseTracker

PARAMS = pose_params().track
SIGMA_R, SIGMA_T = np.deg2rad(1.0), 0.003  # a good registration: 1 degree and 3 mm per axis
COV = np.diag([SIGMA_R**2] * 3 + [SIGMA_T**2] * 3)
W, V = np.array([0.2, -0.1, 0.3]), np.array([0.05, -0.03, 0.02])  # rad/s, m/s: a carried object
R0, T0 = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix(), np.array([0.4, -0.1, 0.8])


def rot(rotvec) -> np.ndarray:
    return Rotation.from_rotvec(rotvec).as_matrix()


def angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.linalg.norm(Rotation.from_matrix(Ra @ Rb.T).as_rotvec()))


def pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def truth(s: float) -> np.ndarray:
    """The constant-velocity target at time s."""
    return pose(rot(W * s) @ R0, T0 + V * s)


def noisy(T: np.ndarray, rng: np.random.Generator, cov: np.ndarray = COV) -> np.ndarray:
    n = rng.multivariate_normal(np.zeros(6), cov)
    return pose(rot(n[:3]) @ T[:3, :3], T[:3, 3] + n[3:])


def converged(params=PARAMS, rate: float = 10.0, until: float = 5.0, seed: int = 0, **kw) -> PoseTracker:
    """A tracker fed noisy measurements of the target up to ``until``."""
    rng, tr = np.random.default_rng(seed), PoseTracker(params, **kw)
    tr.initialise(noisy(truth(0.0), rng), COV, 0.0)
    for k in range(1, int(until * rate) + 1):
        tr.correct(noisy(truth(k / rate), rng), COV, k / rate)
    return tr


def test_the_packaged_settings_load_and_the_gate_is_the_99_9_percent_quantile_for_6_dof():
    assert PoseTracker().params == PARAMS
    assert chi2.cdf(PARAMS.gate_chi2, 6) == pytest.approx(0.999, abs=1e-5)
    assert PARAMS.max_gate_failures >= 2 and 0 < PARAMS.min_fitness < 1 and PARAMS.max_coast_s > 0


def test_a_constant_velocity_target_is_tracked_below_the_measurement_noise():
    """The target does not accelerate, so the filter is given a small process noise (a conveyor's, not the
    arm's): it may then average many measurements. Velocity: each component within 3 sigma of the filter's own
    covariance at every step after convergence (the filter is consistent, see the NEES test, and conservative
    here), and that sigma is a few mm/s and ~0.01 rad/s, so the bound is tight in absolute terms too."""
    params = dataclasses.replace(PARAMS, angular_accel_psd=1e-4, linear_accel_psd=1e-5)
    rate, rng = 30.0, np.random.default_rng(1)
    tr = PoseTracker(params)
    tr.initialise(noisy(truth(0.0), rng), COV, 0.0)
    est_t, meas_t, est_r, meas_r, accepted = [], [], [], [], 0
    for k in range(1, int(20 * rate) + 1):
        s = k / rate
        T, M = truth(s), noisy(truth(s), rng)
        accepted += tr.correct(M, COV, s).accepted
        if s < 8.0:  # converging
            continue
        est_t.append(np.linalg.norm(tr.pose[:3, 3] - T[:3, 3]))
        meas_t.append(np.linalg.norm(M[:3, 3] - T[:3, 3]))
        est_r.append(angle(tr.pose[:3, :3], T[:3, :3]))
        meas_r.append(angle(M[:3, :3], T[:3, :3]))
        w, v = tr.velocity
        sigma = np.sqrt(np.diag(tr._P)[6:])
        assert np.all(np.abs(np.concatenate([w - W, v - V])) < 3 * sigma), s
    assert accepted >= 0.97 * 20 * rate  # the gate drops ~1 % of good measurements, not more
    assert np.mean(est_t) < 0.4 * np.mean(meas_t)
    assert np.mean(est_r) < 0.4 * np.mean(meas_r)
    assert np.sqrt(np.diag(tr._P)[9:]).max() < 0.003 and np.sqrt(np.diag(tr._P)[6:9]).max() < 0.01


def test_the_filter_is_consistent_for_the_motion_it_models():
    """A body whose velocities are random walks with the packaged spectral densities, measured at 10 Hz with the
    gate off: the 12-D error's mean NEES must be ~12 and the innovations' mean squared Mahalanobis distance ~6,
    with about 0.1 % of them past the packaged gate. Samples are correlated over a few corrections, so the bounds
    are wide (about 3 sigma of a mean of ~25 independent ones)."""
    rng, dt, rate, n = np.random.default_rng(2), 1e-3, 10.0, 20_000
    w = np.cumsum(rng.normal(0, np.sqrt(PARAMS.angular_accel_psd * dt), (n, 3)), axis=0)
    v = np.cumsum(rng.normal(0, np.sqrt(PARAMS.linear_accel_psd * dt), (n, 3)), axis=0)
    t, steps, R = T0 + np.cumsum(v * dt, axis=0), Rotation.from_rotvec(w * dt).as_matrix(), [R0]
    for k in range(1, n):
        R.append(steps[k] @ R[-1])
    at_rest = dataclasses.replace(PARAMS, initial_angular_velocity_std=1e-6, initial_linear_velocity_std=1e-6,
                                  gate_chi2=float("inf"))  # the truth starts at rest
    tr, every, nees, d2 = PoseTracker(at_rest), int(1 / rate / dt), [], []
    tr.initialise(noisy(pose(R[0], t[0]), rng), COV, 0.0)
    for k in range(every, n, every):
        d2.append(tr.correct(noisy(pose(R[k], t[k]), rng), COV, k * dt).mahalanobis2)
        if k > 20 * every:
            e = np.concatenate([Rotation.from_matrix(R[k] @ tr.pose[:3, :3].T).as_rotvec(), t[k] - tr.pose[:3, 3],
                                w[k] - tr.velocity[0], v[k] - tr.velocity[1]])
            nees.append(e @ np.linalg.solve(tr._P, e))  # the whole 12-D covariance (the properties give its pose part)
    assert tr.state == "tracking"
    assert 9.0 < np.mean(nees) < 15.0
    assert 5.0 < np.mean(d2) < 7.0 and np.sum(np.array(d2) > PARAMS.gate_chi2) <= 2


def test_prediction_follows_the_constant_velocity_model_exactly():
    tr = converged()
    T, (w, v), s = tr.pose, tr.velocity, tr.time
    chained = copy.deepcopy(tr)
    for d in (0.01, 0.05, 0.2):
        P = tr.predict(s + d)
        np.testing.assert_allclose(P[:3, :3], rot(w * d) @ T[:3, :3], atol=1e-12)
        np.testing.assert_allclose(P[:3, 3], T[:3, 3] + v * d, atol=1e-12)
    for k in range(1, 101):  # one step or a hundred: the same pose (constant velocity composes)
        chained.predict(s + 0.2 * k / 100)
    np.testing.assert_allclose(chained.pose, tr.pose, atol=1e-12)
    np.testing.assert_allclose(chained.velocity[1], v, atol=0)
    # noise-free measurements of a constant-velocity target: the filter converges to it, and then its
    # predictions between corrections are the target's poses
    tr = PoseTracker()
    tr.initialise(truth(0.0), COV, 0.0)
    for k in range(1, 201):
        tr.correct(truth(k / 10), COV, k / 10)
    for d in (0.02, 0.05, 0.1, 0.5):
        P = tr.predict(20.0 + d)
        assert angle(P[:3, :3], truth(20.0 + d)[:3, :3]) < 1e-9
        np.testing.assert_allclose(P[:3, 3], truth(20.0 + d)[:3, 3], atol=1e-9)


def test_a_single_outlier_is_gated_and_does_not_move_the_estimate():
    tr = converged()
    s = tr.time + 0.1
    reference = copy.deepcopy(tr)
    reference.predict(s)
    jumped = truth(s)
    jumped[0, 3] += 0.30
    c = tr.correct(jumped, COV, s)
    assert c == Correction(False, c.mahalanobis2, "gated") and c.mahalanobis2 > PARAMS.gate_chi2
    np.testing.assert_array_equal(tr.pose, reference.pose)
    np.testing.assert_array_equal(tr.covariance, reference.covariance)
    assert tr.state == "tracking"
    c = tr.correct(truth(s + 0.1), COV, s + 0.1)
    assert c.accepted and c.reason == "accepted" and c.mahalanobis2 < PARAMS.gate_chi2


def test_max_gate_failures_outliers_in_a_row_lose_the_track_and_initialise_restarts_it():
    tr, N = converged(), PARAMS.max_gate_failures
    s = tr.time
    s += 0.1
    assert tr.correct(truth(s), COV, s, fitness=PARAMS.min_fitness / 2).reason == "low fitness"  # a failure too
    for _ in range(N - 2):
        s += 0.1
        jumped = truth(s)
        jumped[2, 3] += 0.30
        assert tr.correct(jumped, COV, s).reason == "gated"
    assert tr.state == "tracking"  # one short of the limit
    s += 0.1
    assert tr.correct(truth(s), COV, s).accepted  # a good one resets the count ...
    for _ in range(N):
        s += 0.1
        jumped = truth(s)
        jumped[2, 3] += 0.30
        assert not tr.correct(jumped, COV, s).accepted
    assert tr.state == "lost" and tr.lost  # ... and N in a row lose the track
    c = tr.correct(truth(s + 0.1), COV, s + 0.1)
    assert (c.accepted, c.reason, np.isnan(c.mahalanobis2)) == (False, "not tracking", True)
    tr.initialise(truth(s + 0.2), COV, s + 0.2)
    assert tr.state == "tracking" and tr.correct(truth(s + 0.3), COV, s + 0.3).accepted


def test_coasting_longer_than_max_coast_s_loses_the_track():
    tr = PoseTracker()
    assert tr.state == "idle" and tr.correct(truth(0.0), COV, 0.0).reason == "not tracking"
    tr.initialise(truth(0.0), COV, 0.0)
    tr.predict(PARAMS.max_coast_s)
    assert tr.state == "tracking"  # not longer than max_coast_s yet
    assert tr.correct(truth(PARAMS.max_coast_s), COV, PARAMS.max_coast_s).accepted
    tr.predict(2 * PARAMS.max_coast_s - 0.01)
    assert tr.state == "tracking"  # the accepted correction restarted the clock
    tr.predict(2 * PARAMS.max_coast_s + 0.01)
    assert tr.state == "lost"
    tr.initialise(truth(3.0), COV, 3.0)  # a measurement after too long a gap finds the track lost
    assert tr.correct(truth(3.0 + 1.5 * PARAMS.max_coast_s), COV, 3.0 + 1.5 * PARAMS.max_coast_s).reason \
        == "not tracking" and tr.lost


def test_the_covariance_grows_with_prediction_and_shrinks_with_corrections():
    """In the Loewner order (the difference is positive semidefinite), not only in the trace; and P stays
    symmetric and positive definite."""
    rng, tr = np.random.default_rng(3), PoseTracker()
    tr.initialise(truth(0.0), 4 * COV, 0.0)
    for k in range(1, 30):
        before = tr.covariance
        tr.predict(k / 10)
        predicted = tr.covariance
        assert np.linalg.eigvalsh(predicted - before).min() > -1e-12 * np.trace(before)
        assert np.trace(predicted) > np.trace(before)
        assert tr.correct(noisy(truth(k / 10), rng), COV, k / 10).accepted
        after = tr.covariance
        assert np.linalg.eigvalsh(predicted - after).min() > -1e-12 * np.trace(predicted)
        assert np.trace(after) < np.trace(predicted)
        np.testing.assert_array_equal(tr._P, tr._P.T)
        assert np.linalg.eigvalsh(tr._P).min() > 0


@pytest.mark.parametrize("spin_deg", [90.0, -90.0, 179.0, 37.0])
def test_a_measurement_spun_about_the_symmetry_axis_is_accepted_and_keeps_the_axis(spin_deg):
    axis = np.array([0.0, 0.0, 1.0])
    tr, plain = converged(symmetry_axis=axis), converged()
    s = tr.time + 0.1
    spun = truth(s)
    spun[:3, :3] = spun[:3, :3] @ rot(np.deg2rad(spin_deg) * axis)
    assert plain.correct(spun, COV, s).reason == "gated"  # without the symmetry this is a wrong fit ...
    unspun = copy.deepcopy(tr).correct(truth(s), COV, s)
    c = tr.correct(spun, COV, s)
    assert c.accepted and c.mahalanobis2 == pytest.approx(unspun.mahalanobis2, abs=1e-9)  # ... with it, the same
    true_axis, est_axis = truth(s)[:3, :3] @ axis, tr.pose[:3, :3] @ axis
    assert np.degrees(np.arccos(np.clip(true_axis @ est_axis, -1, 1))) < 3 * np.degrees(SIGMA_R)


def test_a_symmetric_object_measured_at_random_spins_keeps_its_axis():
    axis, rng = np.array([1.0, 1.0, 0.0]) / np.sqrt(2), np.random.default_rng(4)
    tr = PoseTracker(symmetry_axis=axis)
    tr.initialise(truth(0.0), COV, 0.0)
    accepted = 0
    for k in range(1, 101):
        M = noisy(truth(k / 10), rng)
        M[:3, :3] = M[:3, :3] @ rot(rng.uniform(-np.pi, np.pi) * axis)
        accepted += tr.correct(M, COV, k / 10).accepted
    assert tr.state == "tracking" and accepted >= 95
    err = np.degrees(np.arccos(np.clip((truth(10.0)[:3, :3] @ axis) @ (tr.pose[:3, :3] @ axis), -1, 1)))
    assert err < 3 * np.degrees(SIGMA_R)


GOOD_T = truth(0.0)


@pytest.mark.parametrize("call, name", [
    (lambda tr: tr.initialise(np.full((4, 4), np.nan), COV, 0.0), "T"),
    (lambda tr: tr.initialise(np.eye(3), COV, 0.0), "T"),
    (lambda tr: tr.initialise(2 * np.eye(4), COV, 0.0), "T"),
    (lambda tr: tr.initialise("pose", COV, 0.0), "T"),
    (lambda tr: tr.initialise(GOOD_T, np.eye(5), 0.0), "cov6"),
    (lambda tr: tr.initialise(GOOD_T, -np.eye(6), 0.0), "cov6"),
    (lambda tr: tr.initialise(GOOD_T, np.triu(np.ones((6, 6))), 0.0), "cov6"),
    (lambda tr: tr.initialise(GOOD_T, COV, float("inf")), "time"),
    (lambda tr: tr.correct(np.where(np.eye(4) > 0, np.inf, 0.0), COV, 1.0), "T_meas"),
    (lambda tr: tr.correct(GOOD_T[:3], COV, 1.0), "T_meas"),
    (lambda tr: tr.correct(GOOD_T, np.diag([1, 1, 1, 1, 1, -1e-3]), 1.0), "cov6_meas"),
    (lambda tr: tr.correct(GOOD_T, np.full((6, 6), np.nan), 1.0), "cov6_meas"),
    (lambda tr: tr.correct(GOOD_T, COV, -1.0), "time"),
    (lambda tr: tr.correct(GOOD_T, COV, 1.0, fitness=float("nan")), "fitness"),
    (lambda tr: tr.predict(-0.5), "time"),
    (lambda tr: PoseTracker(symmetry_axis=np.zeros(3)), "symmetry_axis"),
    (lambda tr: PoseTracker(symmetry_axis=[0, 1]), "symmetry_axis"),
])
def test_bad_inputs_raise_naming_the_argument(call, name):
    tr = PoseTracker()
    tr.initialise(GOOD_T, COV, 0.0)
    with pytest.raises(ValueError, match=f"^{name}: "):
        call(tr)


def test_an_idle_tracker_has_no_pose():
    with pytest.raises(RuntimeError, match="not initialised"):
        PoseTracker().predict(0.0)
    with pytest.raises(RuntimeError, match="not initialised"):
        _ = PoseTracker().pose


@pytest.mark.parametrize("edit, says", [
    (lambda t: t.update(gate=16.81), "unknown key 'track.gate'"),
    (lambda t: t.pop("max_coast_s"), "missing key 'track.max_coast_s'"),
    (lambda t: t.update(max_gate_failures=2.5), "'track.max_gate_failures' must be an integer"),
])
def test_the_track_settings_are_read_strictly(tmp_path, edit, says):
    raw = json.loads(PARAMS_FILE.read_text())
    assert load_pose_params(PARAMS_FILE).track == PARAMS
    edit(raw["track"])
    path = tmp_path / "params.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(ParamsError, match=f"^{path}: ") as e:
        load_pose_params(path)
    assert says in str(e.value)
