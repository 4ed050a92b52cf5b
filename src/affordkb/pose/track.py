"""A Kalman filter that tracks one object's 6-DoF pose between, and through, the estimator's measurements.

Model: an error-state Kalman filter on SO(3) x R^3 with constant velocity. The nominal state is the pose (R, t)
and the world-frame angular and linear velocities (w, v); between measurements R <- Exp(w dt) R, t <- t + v dt,
and w, v change only by white acceleration noise (spectral densities in TrackParams). The 12-D error state
[dtheta, dt, dw, dv] uses the estimator's conventions (R = Exp(dtheta) R_hat, t = t_hat + dt, world frame), so
its 6x6 covariance is the measurement noise as it stands and the pose block of P means what the estimator's does.
Constant velocity because the control loop wants a pose at 20-500 Hz while registration gives one every 0.1-1 s,
and an object the arm carries or pushes moves smoothly; an object at rest is the case w = v = 0.

Gate: the innovation y (rotation vector of R_meas R_pred^T; t_meas - t_pred) has covariance S = P_pose + cov_meas
when filter and estimator are right, so y^T S^-1 y is chi-square with 6 degrees of freedom. Above the params'
quantile the registration is wrong (a flipped fit, the neighbouring object) rather than news about the pose, and
it is dropped. Several in a row mean the filter is the one that is wrong: the track is lost, as it is after
coasting on the model alone for too long. The caller re-initialises from a fresh estimate.

Reset: after an update the error's mean is moved into the nominal state, and P is mapped with the reset
Jacobian G = blockdiag(I + [dtheta/2]x, I_9) (the exact first-order one, not G = I): the error is now about the
rotated nominal, Exp(e_new) = Exp(e_old) Exp(-dtheta).

Cost, measured (CPU time, best of 5 x 10^4 calls, numpy 1.26, scipy 1.17, this 2-core machine under load):
predict ~45 us, correct ~0.25 ms including its predict and the input checks; about a quarter of that is scipy's Rotation
(from_matrix ~45 us, from_rotvec ~12 us). At 500 Hz predict takes ~2 % of the period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

_I3 = np.eye(3)


@dataclass(frozen=True)
class TrackParams:
    """The filter's settings; pose/params.json's "_why" says why each value."""

    angular_accel_psd: float  # rad^2/s^3: spectral density of the white angular acceleration (world frame)
    linear_accel_psd: float  # m^2/s^3: the same for the linear acceleration
    initial_angular_velocity_std: float  # rad/s per axis at initialise (the velocity itself starts at 0)
    initial_linear_velocity_std: float  # m/s per axis
    gate_chi2: float  # chi-square quantile (6 dof) the innovation's squared Mahalanobis distance must not pass
    max_gate_failures: int  # rejected measurements in a row that lose the track
    min_fitness: float  # a measurement with less fitness is not used and counts as a failure
    max_coast_s: float  # longer than this without an accepted correction loses the track


@dataclass(frozen=True)
class Correction:
    """What one measurement did: reason is "accepted", "gated", "low fitness" or "not tracking"."""

    accepted: bool
    mahalanobis2: float
    reason: str


def _skew(a: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _left_jacobian(phi: np.ndarray) -> np.ndarray:
    """J_l(phi): Exp(phi + d) = Exp(J_l(phi) d) Exp(phi) to first order in d."""
    th, K = float(np.linalg.norm(phi)), _skew(phi)
    if th < 1e-6:
        return _I3 + 0.5 * K + K @ K / 6.0
    return _I3 + (1.0 - np.cos(th)) / th**2 * K + (th - np.sin(th)) / th**3 * K @ K


def _array(name: str, x, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: not an array of numbers: {x!r}") from None
    if a.shape != shape:
        raise ValueError(f"{name}: must have shape {shape}, not {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: has non-finite entries")
    return a


def _pose(name: str, T) -> tuple[np.ndarray, np.ndarray]:
    """(R, t) of a rigid transform; R re-orthonormalised (a float32 pipeline leaves ~1e-7 of drift)."""
    T = _array(name, T, (4, 4))
    R = T[:3, :3]
    if np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-9 or np.abs(R.T @ R - _I3).max() > 1e-4 or np.linalg.det(R) <= 0:
        raise ValueError(f"{name}: not a rigid transform (a rotation, a translation, last row 0 0 0 1)")
    return _orthonormal(R), T[:3, 3].copy()


def _orthonormal(R: np.ndarray) -> np.ndarray:
    """The rotation nearest to an almost-rotation R (polar factor by SVD; cheaper than Rotation.from_matrix)."""
    U, _, Vt = np.linalg.svd(R)
    return U @ Vt


def _covariance(name: str, C) -> np.ndarray:
    """C symmetrised; asymmetry or a negative eigenvalue beyond 1e-9 of its largest entry is an error (the
    estimator symmetrises its covariance; kb/validation.py holds a pose's covariance to the same 1e-9)."""
    C = _array(name, C, (6, 6))
    tol = 1e-9 * max(float(np.abs(C).max()), 1e-300)
    if np.abs(C - C.T).max() > tol:
        raise ValueError(f"{name}: not symmetric")
    C = 0.5 * (C + C.T)
    if np.linalg.eigvalsh(C)[0] < -tol:
        raise ValueError(f"{name}: not positive semidefinite")
    return C


def _scalar(name: str, x) -> float:
    return float(_array(name, x, ()))


class PoseTracker:
    """Tracks one object's pose T_world_object; ``symmetry_axis`` (object frame) for a body of revolution."""

    def __init__(self, params: TrackParams | None = None, symmetry_axis: np.ndarray | None = None):
        if params is None:
            from affordkb.pose.params import pose_params  # params.py imports this module: import when called
            params = pose_params().track
        self.params = params
        self._axis = None
        if symmetry_axis is not None:
            a = _array("symmetry_axis", symmetry_axis, (3,))
            if np.linalg.norm(a) < 1e-9:
                raise ValueError("symmetry_axis: must not be zero")
            self._axis = a / np.linalg.norm(a)
        # the process noise of a step dt is Q = dt^3/3 Q3 + dt^2/2 Q2 + dt Q1
        q = np.diag(np.repeat([params.angular_accel_psd, params.linear_accel_psd], 3))
        self._Q3, self._Q2, self._Q1 = (np.kron(m, q) for m in ([[1, 0], [0, 0]], [[0, 1], [1, 0]], [[0, 0], [0, 1]]))
        self._state, self._failures = "idle", 0
        self._R, self._t, self._w, self._v = _I3.copy(), np.zeros(3), np.zeros(3), np.zeros(3)
        self._P, self._time, self._accepted_at = np.zeros((12, 12)), float("nan"), float("nan")

    def initialise(self, T, cov6, time) -> None:
        """Starts (or restarts) tracking at pose T with covariance cov6, at rest with the params' velocity spread."""
        R, t = _pose("T", T)
        C, time = _covariance("cov6", cov6), _scalar("time", time)
        p = self.params
        self._R, self._t, self._w, self._v = R, t, np.zeros(3), np.zeros(3)
        self._P = np.zeros((12, 12))
        self._P[:6, :6] = C
        self._P[6:9, 6:9] = p.initial_angular_velocity_std**2 * _I3
        self._P[9:, 9:] = p.initial_linear_velocity_std**2 * _I3
        self._time = self._accepted_at = time
        self._state, self._failures = "tracking", 0

    def predict(self, time) -> np.ndarray:
        """The pose at ``time`` (not before the filter's time) by constant velocity; P grows by the process noise.

        First-order error dynamics: dtheta' = Exp(w dt) dtheta + J_l(w dt) dt dw, dt' = dt + dt dv. The noise is the
        discrete white-acceleration one (q dt^3/3, q dt^2/2, q dt per axis), neglecting that w dt turns the angular
        noise within the step (a relative error of order |w| dt).
        """
        time = _scalar("time", time)
        if self._state == "idle":
            raise RuntimeError("predict: the tracker is not initialised (call initialise)")
        dt = time - self._time
        if dt < 0:
            raise ValueError(f"time: {time} is before the filter's time {self._time}; time must not go backwards")
        if dt > 0:
            phi = self._w * dt
            A = Rotation.from_rotvec(phi).as_matrix()
            F = np.eye(12)
            F[:3, :3], F[:3, 6:9], F[3:6, 9:] = A, _left_jacobian(phi) * dt, dt * _I3
            P = F @ self._P @ F.T + dt**3 / 3 * self._Q3 + dt**2 / 2 * self._Q2 + dt * self._Q1
            self._R, self._t = A @ self._R, self._t + self._v * dt
            self._P, self._time = 0.5 * (P + P.T), time
        if self._state == "tracking" and self._time - self._accepted_at > self.params.max_coast_s:
            self._state = "lost"
        return self.pose

    def correct(self, T_meas, cov6_meas, time, fitness=1.0) -> Correction:
        """Predicts to ``time``, gates the measurement, and if it passes updates (Joseph form) and resets.

        ``time`` is the capture time and must not precede the filter's: no out-of-sequence measurements.
        """
        R_m, t_m = _pose("T_meas", T_meas)
        C, time, fitness = _covariance("cov6_meas", cov6_meas), _scalar("time", time), _scalar("fitness", fitness)
        if self._state == "tracking":
            self.predict(time)  # may find the track coasted too long
        if self._state != "tracking":
            return Correction(False, float("nan"), "not tracking")
        if self._axis is not None:
            R_m = self._nearest_symmetric(R_m)
        y = np.concatenate([Rotation.from_matrix(R_m @ self._R.T).as_rotvec(), t_m - self._t])
        S = self._P[:6, :6] + C
        lam, V = np.linalg.eigh(S)  # S^-1 by eigh: faster than inv here, and a pseudo-inverse if S is singular
        S_inv = (V * np.where(lam > 1e-12 * lam[-1], 1.0 / np.maximum(lam, 1e-300), 0.0)) @ V.T
        d2 = float(y @ S_inv @ y)
        p = self.params
        if fitness < p.min_fitness or d2 > p.gate_chi2:
            self._failures += 1
            if self._failures >= p.max_gate_failures:
                self._state = "lost"
            return Correction(False, d2, "low fitness" if fitness < p.min_fitness else "gated")
        K = self._P[:, :6] @ S_inv
        IKH = np.eye(12)
        IKH[:, :6] -= K
        P = IKH @ self._P @ IKH.T + K @ C @ K.T
        dx = K @ y
        self._R = _orthonormal(Rotation.from_rotvec(dx[:3]).as_matrix() @ self._R)
        self._t, self._w, self._v = self._t + dx[3:6], self._w + dx[6:9], self._v + dx[9:]
        G = np.eye(12)
        G[:3, :3] += _skew(0.5 * dx[:3])
        P = G @ P @ G.T
        self._P, self._failures, self._accepted_at = 0.5 * (P + P.T), 0, time
        return Correction(True, d2, "accepted")

    def _nearest_symmetric(self, R_m: np.ndarray) -> np.ndarray:
        """R_m Rot(a, phi) nearest to the prediction: phi maximises tr(M Rot(a, phi)), M = R_pred^T R_m.

        With Rot = I + sin(phi) K + (1 - cos(phi)) K^2, K = [a]x, K^2 = a a^T - I, the trace is
        const + sin(phi) tr(M K) + cos(phi) (tr M - a^T M a), largest at phi = atan2(tr(M K), tr M - a^T M a).
        """
        a = self._axis
        M = self._R.T @ R_m
        phi = np.arctan2(np.trace(M @ _skew(a)), np.trace(M) - a @ M @ a)
        return R_m @ Rotation.from_rotvec(phi * a).as_matrix()

    def _need(self, what: str) -> None:
        if self._state == "idle":
            raise RuntimeError(f"{what}: the tracker is not initialised (call initialise)")

    @property
    def state(self) -> str:
        """"idle" (never initialised), "tracking", or "lost" (until initialise is called again)."""
        return self._state

    @property
    def lost(self) -> bool:
        return self._state == "lost"

    @property
    def time(self) -> float:
        return self._time

    @property
    def pose(self) -> np.ndarray:
        """T_world_object at the last predict or correct."""
        self._need("pose")
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self._R, self._t
        return T

    @property
    def covariance(self) -> np.ndarray:
        """The 6x6 pose covariance [rx, ry, rz, tx, ty, tz], the estimator's convention."""
        self._need("covariance")
        return self._P[:6, :6].copy()

    @property
    def velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """(w, v): world-frame angular (rad/s) and linear (m/s) velocity."""
        self._need("velocity")
        return self._w.copy(), self._v.copy()
