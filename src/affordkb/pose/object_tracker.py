"""One object's pose over time: anchors from its detections, a reference, the estimator and the Kalman filter.

Each new frame with the object's mask is cut into an anchor. While the track holds, the estimator refines the
filter's prediction (a local ICP, milliseconds) and the filter corrects on the result; the first frame, and any
after the track is lost (the filter's gate failed too often, or the fit is too poor), start from scratch with
the estimator's global search. Between frames the filter predicts at the control rate.

Model-free (no reference given): the reference is fused from the anchors kept, in the first anchor's frame, and
grows as new views are kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from affordkb.perception.frame import RGBDFrame
from affordkb.pose.anchors import Anchor, AnchorSet, cut_anchor
from affordkb.pose.errors import PoseError, PoseInputError, PoseLost
from affordkb.pose.estimate import GeometricEstimator, PoseEstimate, PoseEstimator
from affordkb.pose.params import PoseParams, pose_params
from affordkb.pose.reference import AXIS, Reference, fused, view_origin
from affordkb.pose.track import PoseTracker

# A model-free track starts where its first view is, with the uncertainty of a view's centroid.
FIRST_VIEW_COVARIANCE = np.diag([0.05**2] * 3 + [0.005**2] * 3)


@dataclass(frozen=True)
class Observation:
    """What one frame did to the track: the estimate it gave (None when it gave none) and what happened."""

    estimate: PoseEstimate | None
    status: str  # "initialised", "corrected", "gated", "reinitialised", "lost", "no anchor"
    detail: str = ""


class ObjectTracker:
    """Tracks one object; see the module. ``filter=False`` estimates every frame from scratch (an ablation)."""

    def __init__(self, name: str, reference: Reference | None = None, estimator: PoseEstimator | None = None,
                 params: PoseParams | None = None, symmetry: str = "none", filter: bool = True) -> None:
        self.name, self.params = name, params or pose_params()
        self.reference = reference
        self.symmetry = reference.symmetry if reference is not None else symmetry
        self.model_free = reference is None
        self.estimator = estimator or GeometricEstimator(self.params.estimate)
        self.anchors = AnchorSet(self.params.anchors)
        self.use_filter = filter
        axis = AXIS if self.symmetry == "rotational" else None
        self.filter = PoseTracker(self.params.track, symmetry_axis=axis)
        self.last: PoseEstimate | None = None
        self.lost_it = False  # the last restart found nothing: lost until an estimate fits again
        self.view_points: list[np.ndarray] = []  # model-free: the kept anchors' points, for fusion
        self.view_poses: list[np.ndarray] = []

    @property
    def state(self) -> str:
        """"idle" before the first estimate, "tracking", or "lost"."""
        if self.lost_it:
            return "lost"
        if not self.use_filter:
            return "idle" if self.last is None else "tracking"
        return self.filter.state

    def predict(self, time: float) -> np.ndarray | None:
        """The pose at ``time`` (the filter's prediction), or None while there is no track."""
        if not self.use_filter:
            return None if self.last is None else self.last.pose
        if self.state != "tracking":
            return None
        return self.filter.predict(time)

    @property
    def pose(self) -> np.ndarray | None:
        if not self.use_filter:
            return None if self.last is None else self.last.pose
        return self.filter.pose if self.state == "tracking" else None

    @property
    def covariance(self) -> np.ndarray | None:
        if not self.use_filter:
            return None if self.last is None else self.last.covariance
        return self.filter.covariance if self.state == "tracking" else None

    def observe(self, frame: RGBDFrame, mask: np.ndarray, box: tuple[int, int, int, int] | None = None
                ) -> Observation:
        """Take one frame's view of the object (its detection's mask and box)."""
        try:
            anchor = cut_anchor(frame, mask, self.name, box, self.params.anchors)
        except PoseError as e:
            self._coast(frame.time)
            return Observation(None, "no anchor", str(e))
        return self.observe_anchor(anchor)

    def observe_anchor(self, anchor: Anchor) -> Observation:
        if self.model_free and self.reference is None:
            return self._first_view(anchor)
        tracking = self.use_filter and self.state == "tracking"
        try:
            if tracking:
                est = self.estimator.estimate(anchor, self.reference, prior=self.filter.predict(anchor.time))
            else:
                est = self.estimator.estimate(anchor, self.reference)
        except PoseInputError as e:  # too little of it in view to register (a sliver past an occluder)
            self._coast(anchor.time)
            return Observation(None, "no anchor", str(e))
        except PoseLost as e:
            if not tracking:
                self.lost_it = self.last is not None
                return Observation(None, "lost", str(e))
            return self._restart(anchor, f"the refinement lost it ({e})")
        self.last, self.lost_it = est, False
        if not self.use_filter:
            self._keep(anchor, est.pose)
            return Observation(est, "initialised")
        if not tracking:
            self.filter.initialise(est.pose, est.covariance, est.time)
            self._keep(anchor, est.pose)
            return Observation(est, "initialised")
        c = self.filter.correct(est.pose, est.covariance, est.time, est.fitness)
        if self.filter.state == "lost":
            return self._restart(anchor, f"the filter lost it ({c.reason})")
        if c.accepted:
            self._keep(anchor, self.filter.pose)
            return Observation(est, "corrected")
        return Observation(est, "gated", c.reason)

    # -- the steps -------------------------------------------------------------------------------------
    def _first_view(self, anchor: Anchor) -> Observation:
        T = view_origin(anchor.points)
        self.view_points, self.view_poses = [anchor.points], [T]
        self.reference = fused(self.view_points, self.view_poses, self.symmetry, self.params.estimate)
        self.anchors.offer(anchor, T)
        self.last = PoseEstimate(self.name, T, FIRST_VIEW_COVARIANCE.copy(), 1.0, 0.0, anchor.time, "first view")
        if self.use_filter:
            self.filter.initialise(T, FIRST_VIEW_COVARIANCE, anchor.time)
        return Observation(self.last, "initialised", "model-free: the reference is this view")

    def _restart(self, anchor: Anchor, why: str) -> Observation:
        """Re-initialise from scratch on this anchor (the filter's state is dropped)."""
        try:
            est = self.estimator.estimate(anchor, self.reference)
        except PoseLost as e:
            self.lost_it = True
            return Observation(None, "lost", f"{why}; from scratch: {e}")
        self.last, self.lost_it = est, False
        self.filter.initialise(est.pose, est.covariance, est.time)
        return Observation(est, "reinitialised", why)

    def _keep(self, anchor: Anchor, pose: np.ndarray) -> None:
        if self.anchors.offer(anchor, pose) and self.model_free:
            self.view_points.append(anchor.points)
            self.view_poses.append(np.array(pose))
            self.reference = fused(self.view_points, self.view_poses, self.symmetry, self.params.estimate)

    def _coast(self, time: float) -> None:
        if self.use_filter and self.state == "tracking":
            self.filter.predict(time)
