"""Pose estimation: register what the camera sees of an object to its reference model.

:class:`PoseEstimator` is the interface; :class:`GeometricEstimator` is ours. It works on RGB-D geometry alone:
several orientation hypotheses (each of the reference's axes pointing up, turned about the vertical in steps)
are refined by a coarse point-to-plane ICP, the best few by a fine one, and the best fit wins. The registration
is small_gicp's (point-to-plane ICP with its Hessian, which gives the covariance). The paper's estimator,
Any6D, is a neural network whose weights cannot be fetched here; one with weights on disk would implement
:class:`PoseEstimator` as the OWLv2 detector adapter implements the detector interface.

Conventions: a pose is the 4x4 T_world_object; its 6x6 covariance is in the order [rx, ry, rz, tx, ty, tz],
the rotation error a world-frame rotation vector (R = Exp(dtheta) R_hat) and the translation error world-frame
(t = t_hat + dt).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import small_gicp
from scipy.spatial.transform import Rotation

from affordkb.pose.anchors import Anchor
from affordkb.pose.errors import PoseInputError, PoseLost
from affordkb.pose.params import EstimateParams, pose_params
from affordkb.pose.reference import Reference

# small_gicp skips a source cloud of this many points or fewer (it prints a warning and returns the start).
SMALL_GICP_MIN_SOURCE = 10

# Prior information added to the registration's: a pose the points cannot fix (a can's turn about its axis)
# gets a variance of about one radian squared, or of 10 cm squared, instead of an infinite one.
PRIOR_ROTATION_VAR, PRIOR_TRANSLATION_VAR = 1.0, 0.01


@dataclass(frozen=True)
class PoseEstimate:
    """An object's estimated pose and how well it fits.

    Attributes:
        name: The object.
        pose: 4x4 T_world_object.
        covariance: 6x6 (see the module's conventions).
        fitness: The share of observed points within ``inlier_m`` of the reference.
        rmse: Root mean square distance of those inliers (m).
        time: The time of the observation (s).
        source: What made it: the estimator's name, or "tracker".
        hypotheses: How many initial orientations were tried (0 for a refinement from a prior).
    """

    name: str
    pose: np.ndarray
    covariance: np.ndarray
    fitness: float
    rmse: float
    time: float
    source: str
    hypotheses: int = 0

    @property
    def R(self) -> np.ndarray:
        return self.pose[:3, :3]

    @property
    def t(self) -> np.ndarray:
        return self.pose[:3, 3]


class PoseEstimator(Protocol):
    """Estimates an object's pose from an anchor (its crop and observed points) and a reference."""

    name: str

    def estimate(self, anchor: Anchor, reference: Reference, prior: np.ndarray | None = None) -> PoseEstimate:
        """From scratch, or refined from ``prior`` (a 4x4 world pose) when one is given. Raises PoseInputError
        on bad input and PoseLost when nothing fits."""
        ...


class GeometricEstimator:
    """Orientation hypotheses, then coarse and fine point-to-plane ICP (small_gicp); see the module."""

    name = "icp"

    def __init__(self, params: EstimateParams | None = None) -> None:
        self.params = params or pose_params().estimate

    def estimate(self, anchor: Anchor, reference: Reference, prior: np.ndarray | None = None) -> PoseEstimate:
        p = self.params
        observed = np.asarray(anchor.points, dtype=float)
        if observed.ndim != 2 or observed.shape[1] != 3:
            raise PoseInputError(f"observed points of {anchor.name} must be (N, 3), got {observed.shape}")
        observed = observed[np.isfinite(observed).all(axis=1)]
        if len(observed) < p.min_points:
            raise PoseInputError(f"{anchor.name} has {len(observed)} observed points; estimation needs {p.min_points}")
        target, tree, kd = reference.prepared(p.voxel_m)
        source = small_gicp.voxelgrid_sampling(observed, p.voxel_m)
        if source.size() <= SMALL_GICP_MIN_SOURCE:
            raise PoseInputError(f"{anchor.name}'s {len(observed)} observed points fill only {source.size()} voxels "
                                 f"of {p.voxel_m} m; registration needs more than {SMALL_GICP_MIN_SOURCE}")
        # Coarse on coarser clouds: the hypotheses only need sorting, and this stage is most of the cost. A small
        # object's coarse cloud can be too small to register: then the coarse stage works on the fine one.
        c_target, c_tree, _ = reference.prepared(p.coarse_voxel_m)
        c_source = small_gicp.voxelgrid_sampling(observed, p.coarse_voxel_m)
        if c_source.size() <= SMALL_GICP_MIN_SOURCE:
            c_target, c_tree, c_source = target, tree, source
        if prior is not None:
            # A coarse pass first even from a prior: the fine one's short reach leaves a mug turned a few
            # degrees (its handle the only cue) in a local minimum.
            coarse = self._align(c_target, c_tree, c_source, np.linalg.inv(prior), p.coarse_distance_m,
                                 p.coarse_iterations)
            starts, tried = [coarse.T_target_source], 0
        else:
            c_points = np.asarray(c_source.points())[:, :3]
            starts = [np.linalg.inv(T) for T in self.hypotheses(observed, anchor.view, reference)]
            tried = len(starts)
            coarse = [self._align(c_target, c_tree, c_source, T, p.coarse_distance_m, p.coarse_iterations)
                      for T in starts]
            probe = reference.points[:: max(1, len(reference.points) // 300)]
            coarse.sort(key=lambda r: -(self._fit(kd, c_points, r.T_target_source)[0]
                                        - self._free_space(anchor, probe, r.T_target_source)))
            starts = [r.T_target_source for r in coarse[: p.keep]]
        fine = [self._align(target, tree, source, T, p.fine_distance_m, p.fine_iterations) for T in starts]
        probe = reference.points[:: max(1, len(reference.points) // 1000)]
        scored = [(self._fit(kd, observed, r.T_target_source), self._free_space(anchor, probe, r.T_target_source), r)
                  for r in fine]
        (fitness, rmse), _seen_through, best = max(scored, key=lambda s: (s[0][0] - s[1], -s[0][1]))
        if fitness < p.min_fitness:
            raise PoseLost(anchor.name, fitness, p.min_fitness)
        pose = np.linalg.inv(best.T_target_source)
        cov = self._covariance(best.T_target_source, pose, target, tree, source)
        return PoseEstimate(anchor.name, pose, cov, fitness, rmse, anchor.time, self.name, tried)

    # -- the steps -------------------------------------------------------------------------------------
    def hypotheses(self, observed: np.ndarray, view: np.ndarray, reference: Reference) -> list[np.ndarray]:
        """Initial world poses: each reference axis up (both signs), turned about the vertical in steps, placed
        so the reference's near side sits on the observed centroid (a camera sees the near side only).

        A reference symmetric about its axis needs no turns while that axis is up.
        """
        ups = [Rotation.identity(), Rotation.from_euler("x", 180, degrees=True),
               Rotation.from_euler("x", 90, degrees=True), Rotation.from_euler("x", -90, degrees=True),
               Rotation.from_euler("y", 90, degrees=True), Rotation.from_euler("y", -90, degrees=True)]
        centre, out = observed.mean(axis=0), []
        ref = reference.points[:: max(1, len(reference.points) // 500)]  # enough to place the near side
        for i, up in enumerate(ups):
            # Standing objects (their axis up) are the common case, and a mug's turn has one cue (its handle),
            # which the ICP pulls in from about 15 degrees only: finer turns there.
            n = self.params.yaw_hypotheses_upright if i < 2 else self.params.yaw_hypotheses
            turns = 1 if (reference.symmetry == "rotational" and i < 2) else n
            for k in range(turns):
                R = (Rotation.from_euler("z", 360.0 * k / n, degrees=True) * up).as_matrix()
                along = (ref @ R.T) @ view
                # The near side is where the view first meets the model: put its mean depth on the observation's.
                near = along <= np.quantile(along, 0.25)
                T = np.eye(4)
                T[:3, :3] = R
                T[:3, 3] = centre - (ref[near] @ R.T).mean(axis=0)
                out.append(T)
        return out

    @staticmethod
    def _align(target, tree, source, T_init, distance: float, iterations: int):
        return small_gicp.align(target, source, tree, init_T_target_source=T_init, registration_type="PLANE_ICP",
                                max_correspondence_distance=distance, max_iterations=iterations)

    def _fit(self, kd, observed: np.ndarray, T_object_world: np.ndarray) -> tuple[float, float]:
        """(fitness, inlier RMSE) of the observed points moved into the reference's frame."""
        moved = observed @ T_object_world[:3, :3].T + T_object_world[:3, 3]
        d, _ = kd.query(moved, distance_upper_bound=self.params.inlier_m)
        inl = np.isfinite(d)
        return float(inl.mean()), float(np.sqrt(np.mean(d[inl] ** 2))) if inl.any() else float("inf")

    def _free_space(self, anchor: Anchor, probe: np.ndarray, T_object_world: np.ndarray) -> float:
        """The share of reference points the camera would have seen in front of what it saw.

        The space between the camera and an observed surface is empty, so a pose that puts the model there is
        wrong however well it fits the points (an upside-down mug fits its rim and walls as well as an upright
        one). Points that project outside the crop or onto pixels without depth say nothing.
        """
        T = np.linalg.inv(anchor.extrinsics) @ np.linalg.inv(T_object_world)  # object -> camera
        p = probe @ T[:3, :3].T + T[:3, 3]
        z = p[:, 2]
        front = z > 1e-6
        if not front.any():
            return 1.0
        k = anchor.intrinsics
        u = np.floor(k[0, 0] * p[front, 0] / z[front] + k[0, 2]).astype(int)
        v = np.floor(k[1, 1] * p[front, 1] / z[front] + k[1, 2]).astype(int)
        h, w = anchor.depth.shape
        inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
        if not inside.any():
            return 0.0
        seen = anchor.depth[v[inside], u[inside]]
        known = np.isfinite(seen) & (seen > 0)
        ahead = z[front][inside][known] < seen[known] - self.params.free_space_m
        return float(ahead.sum()) / len(probe)

    def _covariance(self, T_object_world: np.ndarray, pose: np.ndarray, target, tree, source) -> np.ndarray:
        """The 6x6 covariance of the world pose from the point-to-plane Hessian at the solution.

        Built here, not read from small_gicp: its PLANE_ICP factor weighs the residual by the normal component
        by component (H = J^T diag(n)^2 J), which stiffens the directions along the surface; a can's free turn
        about its axis would look nearly as certain as the others. The residual of an observed point is
        n . (q - T p) for its nearest reference point q with normal n, its Jacobian in a right perturbation of
        T_object_world, rotation first; the noise variance is the mean squared residual. The perturbation is
        then carried over to ours (T_world_object, rotation in the world frame, translation decoupled):
        dtheta = -phi, dt = [t]x phi - rho.
        """
        src = np.asarray(source.points())[:, :3]
        moved = src @ T_object_world[:3, :3].T + T_object_world[:3, 3]
        idx, sq = (np.asarray(a) for a in tree.batch_nearest_neighbor_search(moved))
        ok = (idx >= 0) & (sq < self.params.fine_distance_m ** 2)
        if ok.sum() < 7:
            return np.diag([PRIOR_ROTATION_VAR] * 3 + [PRIOR_TRANSLATION_VAR] * 3)
        n = np.asarray(target.normals())[idx[ok], :3]
        r = np.einsum("ij,ij->i", n, np.asarray(target.points())[idx[ok], :3] - moved[ok])
        n_src = n @ T_object_world[:3, :3]  # the normals in the observed points' frame
        jac = np.hstack([np.cross(n_src, src[ok]), -n_src])
        sigma2 = max(float(r @ r) / (int(ok.sum()) - 6), 1e-10)
        J = np.zeros((6, 6))
        J[:3, :3] = -np.eye(3)
        J[3:, :3] = _skew(pose[:3, 3])
        J[3:, 3:] = -np.eye(3)
        # The data's information carried into our coordinates, then the prior added there: added in the right
        # perturbation's, whose rotation is about the world origin, it would fix a can's free turn through the
        # lever arm of its distance from that origin.
        J_inv = np.linalg.inv(J)
        info = J_inv.T @ (jac.T @ jac / sigma2) @ J_inv
        info += np.diag([1 / PRIOR_ROTATION_VAR] * 3 + [1 / PRIOR_TRANSLATION_VAR] * 3)
        cov = np.linalg.inv(info)
        return (cov + cov.T) / 2


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
