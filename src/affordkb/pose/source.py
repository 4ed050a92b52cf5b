"""The pose tracker as a pose source for the execution monitor (``affordkb.execution.poses.PoseSource``).

:class:`TrackedPoses` holds one :class:`~affordkb.pose.object_tracker.ObjectTracker` per object. Asked for poses
at a new time it predicts every track to that time, and at most every ``period_s`` (pose/params.json "source") it
takes a new frame (from the ``look`` it is given: render and detect) and corrects each track on its detection.
What it returns is what the camera and the filter say, never the simulator's state: an object whose track is
lost keeps its last pose.
A frame's new estimates are handed together to ``on_estimates`` (the pipeline writes them to the knowledge base in
one commit: one per frame, not one per object).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import trimesh

from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.perception.association import Expected, associate, centroid, point
from affordkb.perception.detectors.base import Detection
from affordkb.perception.frame import RGBDFrame
from affordkb.pose.estimate import PoseEstimate
from affordkb.pose.object_tracker import ObjectTracker
from affordkb.pose.params import pose_params
from affordkb.pose.reference import Reference

Look = Callable[[float], tuple[RGBDFrame, list[Detection]]]


class TrackedPoses:
    """Object poses from the camera through the trackers; see the module."""

    def __init__(self, trackers: dict[str, ObjectTracker], look: Look, clock: Callable[[], float],
                 period_s: float | None = None,
                 on_estimates: Callable[[list[PoseEstimate]], None] | None = None,
                 labels: dict[str, str] | None = None) -> None:
        self.trackers, self.look, self.clock = trackers, look, clock
        # Which detection is which track, when the detector does not say (perception.association): the label a
        # track's detections carry, and where its points were last seen, in the object's frame when it had a pose.
        self.labels = dict(labels or {})
        self._seen_at: dict[str, tuple[np.ndarray, bool]] = {}
        self.period_s = pose_params().source.period_s if period_s is None else period_s
        self.on_estimates = on_estimates
        self.frames = 0  # frames taken
        self.statuses: dict[str, list[str]] = {n: [] for n in trackers}
        self._now: float | None = None
        self._last_frame = -np.inf
        self._looked_again: float | None = None  # when an unseen object was last looked for again
        self._held: dict[str, np.ndarray] = {}  # the last pose of each object, kept when its track is lost
        self._geometry: dict[str, ObjectGeometry] = {}

    @classmethod
    def start(cls, references: dict[str, Reference | None], look: Look, clock: Callable[[], float],
              symmetries: dict[str, str] | None = None,
              first: tuple[RGBDFrame, list[Detection]] | None = None, **kwargs) -> TrackedPoses:
        """Trackers for the objects named in ``references`` (None: model-free), initialised on a first frame:
        ``first`` (a frame and its detections: the perception a plan was made on, so every object planned
        around has a track), else one taken with ``look``."""
        trackers = {n: ObjectTracker(n, r, symmetry=(symmetries or {}).get(n, "none")) for n, r in references.items()}
        source = cls(trackers, look, clock, **kwargs)
        if first is None:
            source.update(force=True)
        else:
            now = float(clock())
            frame, detections = first
            frame = dataclasses.replace(frame, time=now)
            source._now = source._last_frame = now
            source._observe(now, (frame, detections))
            # An object seen but not registered to its mesh (too few points, nothing fits) is tracked model-free
            # from this view: the monitor must have a pose of everything the plan was made around.
            for det in detections:
                if det.name in trackers and det.name not in source._held:
                    tracker = source.trackers[det.name] = ObjectTracker(det.name, None)
                    obs = tracker.observe(frame, det.mask, det.box)
                    source.statuses[det.name].append(f"model-free: {obs.status}")
                    if tracker.pose is not None:
                        source._held[det.name] = tracker.pose
        return source

    # -- PoseSource ----------------------------------------------------------------------------------
    @property
    def names(self) -> list[str]:
        """The objects that have a pose (a track, or a last pose)."""
        self.update()
        return [n for n in self.trackers if n in self._held]

    @property
    def time(self) -> float:
        return float(self.clock())

    def pose(self, name: str) -> np.ndarray:
        self.update()
        if name not in self._held and name in self.trackers and self._looked_again != self._now:
            # Tracked but never seen (a detection the noise dropped): look again now, as a robot would (once per
            # instant, however often it is asked).
            self._looked_again = self._now
            for _ in range(pose_params().source.look_again):
                self.update(force=True)
                if name in self._held:
                    break
        if name not in self._held:
            raise KeyError(f"no pose of {name!r}: it has not been seen (tracked: {', '.join(self.names)})")
        return self._held[name]

    def joints(self, name: str) -> tuple[float, ...]:
        """A tracker sees a rigid reference: no joints (a fixture's door is not tracked)."""
        return ()

    def geometry(self, name: str) -> ObjectGeometry:
        """The reference's convex pieces at the tracked pose (mesh pieces; model-free: the fused points' hull)."""
        pose = self.pose(name)
        if name not in self._geometry:
            self._geometry[name] = _rest_geometry(name, self.trackers[name].reference)
        rest = self._geometry[name]
        pieces = {p: [m.copy().apply_transform(pose) for m in ms] for p, ms in rest.pieces.items()}
        parts = {p: trimesh.util.concatenate(ms) for p, ms in pieces.items()}
        return ObjectGeometry(name, parts, pose[:3, :3] @ rest.com + pose[:3, 3], pieces=pieces)

    # -- updating --------------------------------------------------------------------------------------
    def update(self, force: bool = False) -> None:
        """Predict every track to now; take a frame and correct when one is due (or ``force``)."""
        now = float(self.clock())
        if now == self._now and not force:
            return
        self._now = now
        if force or now - self._last_frame >= self.period_s - 1e-9:
            self._last_frame = now
            self._observe(now)
        else:
            for name, tracker in self.trackers.items():
                pose = tracker.predict(now)
                if pose is not None:
                    self._held[name] = pose

    def _observe(self, now: float, seen: tuple[RGBDFrame, list[Detection]] | None = None) -> None:
        frame, detections = seen if seen is not None else self.look(now)
        self.frames += 1
        seen = self._associate(frame, detections)
        estimates: list[PoseEstimate] = []
        for name, tracker in self.trackers.items():
            det, at = seen.get(name, (None, None))
            if det is None:
                pose = tracker.predict(now)
                self.statuses[name].append("not detected")
            else:
                obs = tracker.observe(frame, det.mask, det.box)
                pose = tracker.pose
                self.statuses[name].append(obs.status)
                if obs.estimate is not None and pose is not None:
                    estimates.append(PoseEstimate(name, pose, tracker.covariance, obs.estimate.fitness,
                                                  obs.estimate.rmse, now, "tracker"))
            if pose is not None:
                self._held[name] = pose
            if det is not None:
                if pose is None:
                    self._seen_at[name] = (at, False)
                else:
                    inv = np.linalg.inv(pose)
                    self._seen_at[name] = (inv[:3, :3] @ at + inv[:3, 3], True)
        if estimates and self.on_estimates is not None:
            self.on_estimates(estimates)

    def _associate(self, frame: RGBDFrame, detections: list[Detection]
                   ) -> dict[str, tuple[Detection, np.ndarray]]:
        """Track name -> its detection in this frame and where that lies (its points' centroid): by name where
        the detector names them, else by label and the track's predicted position (``associate_within_m``)."""
        named = {d.name: (d, centroid(frame, d.mask)) for d in detections if d.name in self.trackers}
        anonymous = [d for d in detections if d.name is None]
        if not anonymous:
            return named
        gate = pose_params().source.associate_within_m
        expected = []
        for name in self.trackers:
            if name in named:
                continue
            at = self._expected_at(name)
            if at is None:  # never seen: by its label alone, after every track expected somewhere
                expected.append(Expected(name, self.labels.get(name), gate=gate))
            else:
                expected.append(point(name, self.labels.get(name), at, gate))
        kinds = [d.label for d in anonymous]
        at = [centroid(frame, d.mask) for d in anonymous]
        for i, name in associate(kinds, at, expected).items():
            named[name] = (anonymous[i], at[i])
        return named

    def _expected_at(self, name: str) -> np.ndarray | None:
        """Where ``name``'s points should be now: where they were last seen, carried by its track's motion."""
        if name not in self._seen_at:
            return None
        at, local = self._seen_at[name]
        pose = self._held.get(name)
        if not local or pose is None:
            return at
        return pose[:3, :3] @ at + pose[:3, 3]


def _rest_geometry(name: str, reference: Reference | None) -> ObjectGeometry:
    """The reference in its own frame as convex pieces, one part ("body")."""
    if reference is not None and reference.mesh is not None:
        pieces = [p.convex_hull for p in reference.mesh.split(only_watertight=False)] or [reference.mesh.convex_hull]
    else:
        pieces = [trimesh.convex.convex_hull(reference.points)]
    com = np.mean(np.vstack([p.vertices for p in pieces]), axis=0)
    return ObjectGeometry(name, {"body": trimesh.util.concatenate(pieces)}, com, pieces={"body": pieces})
