"""Anchors: the crops a few-shot pose estimator is given, cut automatically from a detection.

The paper (Sec. III-D) queries perception for the target, grows its box by 10 % and feeds the crop and the scene
to the estimator; no anchor is chosen by hand. An :class:`Anchor` holds that crop (RGB, depth, mask), the
object's observed points in the world frame and the camera it was seen from. An :class:`AnchorSet` keeps several
per object as the view changes: a new one when the direction the camera looks at the object from differs from
every kept anchor's by more than a set angle, up to a cap.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from affordkb.perception.frame import RGBDFrame
from affordkb.pose.errors import PoseInputError
from affordkb.pose.params import AnchorParams, pose_params


@dataclass(frozen=True)
class Anchor:
    """One view of one object, cut from a frame.

    Attributes:
        name: The object.
        box: The grown box (x0, y0, x1, y1), clipped to the image: pixels, inclusive-exclusive.
        rgb, depth, mask: The crops of that box (rgb may be None).
        intrinsics: The crop's own pinhole matrix (the principal point moved by the box's corner).
        extrinsics: The camera-to-world pose.
        points: World-frame points of the mask's pixels with depth, (N, 3).
        time: When the frame was taken (s).
    """

    name: str
    box: tuple[int, int, int, int]
    rgb: np.ndarray | None
    depth: np.ndarray
    mask: np.ndarray
    intrinsics: np.ndarray
    extrinsics: np.ndarray
    points: np.ndarray
    time: float = 0.0

    @property
    def camera_position(self) -> np.ndarray:
        return self.extrinsics[:3, 3]

    @property
    def view(self) -> np.ndarray:
        """Unit direction from the camera to the observed points' centroid (world frame)."""
        d = self.points.mean(axis=0) - self.camera_position
        return d / np.linalg.norm(d)


def grow_box(box: tuple[int, int, int, int], shape: tuple[int, int], grow: float) -> tuple[int, int, int, int]:
    """The box grown by ``grow`` of its width and height on each side, clipped to an image of ``shape``."""
    x0, y0, x1, y1 = box
    h, w = shape
    if x1 <= x0 or y1 <= y0:
        raise PoseInputError(f"box {box} is empty (x1 <= x0 or y1 <= y0)")
    dx, dy = grow * (x1 - x0), grow * (y1 - y0)
    g = (int(np.floor(x0 - dx)), int(np.floor(y0 - dy)), int(np.ceil(x1 + dx)), int(np.ceil(y1 + dy)))
    c = (max(g[0], 0), max(g[1], 0), min(g[2], w), min(g[3], h))
    if c[2] <= c[0] or c[3] <= c[1]:
        raise PoseInputError(f"box {box} lies off the {w}x{h} image")
    return c


def cut_anchor(frame: RGBDFrame, mask: np.ndarray, name: str, box: tuple[int, int, int, int] | None = None,
               params: AnchorParams | None = None) -> Anchor:
    """The anchor of one detection: its box grown (by ``params.grow``), cut from the frame.

    Raises PoseInputError when the mask is empty or of the wrong shape, the box is off the image, the masked
    depth holds NaN, or fewer than ``params.min_points`` masked pixels have depth.
    """
    p = params or pose_params().anchors
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != frame.shape:
        raise PoseInputError(f"mask of {name} has shape {mask.shape}, the frame is {frame.shape}")
    if not mask.any():
        raise PoseInputError(f"mask of {name} is empty")
    if box is None:
        ys, xs = np.nonzero(mask)
        box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)
    x0, y0, x1, y1 = grow_box(box, frame.shape, p.grow)
    depth = np.asarray(frame.depth)[y0:y1, x0:x1]
    crop_mask = mask[y0:y1, x0:x1]
    nan = int(np.isnan(depth[crop_mask]).sum())
    if nan:
        raise PoseInputError(f"depth of {name} has {nan} NaN pixels in its mask; mark missing depth with 0")
    inside = np.zeros_like(mask)
    inside[y0:y1, x0:x1] = crop_mask
    points = frame.points(inside)
    if len(points) < p.min_points:
        raise PoseInputError(f"{name} has {len(points)} masked pixels with depth; an anchor needs {p.min_points}")
    k = np.array(frame.intrinsics, dtype=float)
    k[0, 2] -= x0
    k[1, 2] -= y0
    rgb = None if frame.rgb is None else np.array(frame.rgb[y0:y1, x0:x1])
    return Anchor(name=name, box=(x0, y0, x1, y1), rgb=rgb, depth=np.array(depth), mask=np.array(crop_mask),
                  intrinsics=k, extrinsics=np.array(frame.extrinsics, dtype=float), points=points, time=frame.time)


@dataclass
class AnchorSet:
    """The anchors kept for one object: a new view is kept when it differs enough from every kept one.

    View directions are compared in the object's frame when the object's pose at each anchor is known (an
    object that turns shows a new side to a still camera), else in the world frame.
    """

    params: AnchorParams = field(default_factory=lambda: pose_params().anchors)
    anchors: list[Anchor] = field(default_factory=list)
    poses: list[np.ndarray | None] = field(default_factory=list)

    def offer(self, anchor: Anchor, pose: np.ndarray | None = None) -> bool:
        """Keep ``anchor`` if its view is new (see the class); returns whether it was kept."""
        view = _object_view(anchor.view, pose)
        limit = np.cos(np.radians(self.params.new_view_deg))
        for kept, kept_pose in zip(self.anchors, self.poses):
            if float(view @ _object_view(kept.view, kept_pose if pose is not None else None)) > limit:
                return False
        self.anchors.append(anchor)
        self.poses.append(None if pose is None else np.array(pose, dtype=float))
        if len(self.anchors) > self.params.cap:
            # The first anchor defines a model-free reference's frame: it stays; the oldest after it goes.
            del self.anchors[1], self.poses[1]
        return True

    def nearest(self, view: np.ndarray) -> Anchor:
        """The kept anchor seen from the direction closest to ``view`` (world frame)."""
        if not self.anchors:
            raise PoseInputError("no anchors kept")
        return max(self.anchors, key=lambda a: float(a.view @ view))

    def __len__(self) -> int:
        return len(self.anchors)


def _object_view(view: np.ndarray, pose: np.ndarray | None) -> np.ndarray:
    return view if pose is None else np.asarray(pose)[:3, :3].T @ view
