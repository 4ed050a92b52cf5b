"""Objects as perceived: label, category, mask, points, position, extent, parts and centre of mass."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from rdflib import URIRef
from scipy.spatial import ConvexHull, QhullError

from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.perception.completion import SupportPlane, completed_parts, hull_mass
from affordkb.perception.detectors.base import Detection
from affordkb.perception.frame import FrameError, RGBDFrame

MIN_POINTS = 8  # fewer points than this give no usable geometry


@dataclass
class Part:
    name: str          # `mug0_handle`
    cls: URIRef        # akb:Handle
    points: np.ndarray
    lo: np.ndarray     # axis-aligned box, world frame
    hi: np.ndarray

    @property
    def centre(self) -> np.ndarray:
        return (self.lo + self.hi) / 2


@dataclass
class PerceivedObject:
    """One object of the scene graph, in the world frame.

    `lo`/`hi` bound its visible points; `centre_of_mass` is the centroid of its parts' completed hulls when
    the frame shows the support plane (perception.completion), else of its parts' boxes, each weighed by the
    density of the category's material (uniform density within a part, as the paper assumes).
    """

    name: str
    label: str
    category: URIRef
    confidence: float
    mask: np.ndarray
    box: tuple[int, int, int, int]
    points: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    parts: list[Part] = field(default_factory=list)
    centre_of_mass: np.ndarray | None = None
    mass: float | None = None
    hull: np.ndarray | None = None  # vertices of the convex hull of the points (for FCL)

    @property
    def position(self) -> np.ndarray:
        return (self.lo + self.hi) / 2

    @property
    def extent(self) -> np.ndarray:
        return self.hi - self.lo


def perceive(frame: RGBDFrame, det: Detection, name: str, category: URIRef, know: CategoryKnowledge,
             part_classes: dict[str, URIRef], support: SupportPlane | None = None) -> PerceivedObject:
    """Geometry of one detection, its shape completed down to `support` when the frame shows one (see
    :func:`mass_model`). Raises FrameError when its mask is empty or has no depth."""
    if det.mask.shape != frame.shape:
        raise FrameError(f"mask of {name} has shape {det.mask.shape}, the frame is {frame.shape}")
    if not det.mask.any():
        raise FrameError(f"mask of {name} is empty")
    mask = det.mask
    pts = frame.points(mask)
    if len(pts) < MIN_POINTS:
        raise FrameError(f"{name} has only {len(pts)} pixels with depth; need {MIN_POINTS}")
    obj = PerceivedObject(name=name, label=det.label, category=category, confidence=float(det.score),
                          mask=mask, box=det.box or (0, 0, 0, 0), points=pts,
                          lo=pts.min(axis=0), hi=pts.max(axis=0), hull=convex_hull(pts))
    if det.parts:
        part_points = {part: frame.points(m & mask) for part, m in exclusive_parts(det.parts).items()}
    else:  # no part masks from the detector: split the points as the category's part layout says
        from affordkb.perception.parts import segment_parts

        # A mug's body is round even though its handle breaks its symmetry; a basket's is not.
        round_body = category in {AKB.Mug, AKB.Cup} or know.symmetry(category) == AKB.RotationalSymmetry
        masks = segment_parts(pts, know.parts(category), round_body)
        part_points = {part: pts[m] for part, m in masks.items()}
        part_classes = {**{p: AKB[p.capitalize()] for p in part_points}, **part_classes}
    for part_name, ppts in part_points.items():
        if len(ppts) >= MIN_POINTS and part_name in part_classes:
            obj.parts.append(Part(f"{name}_{part_name}", part_classes[part_name], ppts,
                                  ppts.min(axis=0), ppts.max(axis=0)))
    obj.mass, obj.centre_of_mass = mass_model(obj, know.density(category), support, know)
    return obj


def exclusive_parts(parts: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Masks that share no pixel: a pixel two masks claim goes to the one it lies deeper inside.

    Masks a few pixels too large (a learned segmenter's, the sim detector's noise) overlap where things meet: a
    mug's handle would take in a strip of its body (its hull then reaches into the body, and every grasp on it
    meets the body), a plate the foot of the mug standing on it (its top would rise to the mug's wall, and the
    mug would not be on it). Masks that do not overlap are returned as they are.
    """
    from scipy.ndimage import distance_transform_edt

    if len(parts) < 2:
        return parts
    claims = np.zeros(np.shape(next(iter(parts.values()))), dtype=np.uint16)
    for m in parts.values():
        claims += m
    if claims.max(initial=0) <= 1:
        return parts  # nothing contested: no distance transforms (a frame may hold a thousand masks)
    names = list(parts)
    depth = np.stack([distance_transform_edt(parts[n]) for n in names])  # 0 outside each mask
    owner = depth.argmax(axis=0)
    return {n: parts[n] & (owner == i) for i, n in enumerate(names)}


def mass_model(obj: PerceivedObject, density: float | None, support: SupportPlane | None = None,
               know: CategoryKnowledge | None = None) -> tuple[float | None, np.ndarray]:
    """Mass and centre of mass at the category's density: of the parts' completed hulls when the support
    plane is known (the same estimate the planner gets from perception.completion.perceived_geometry), else
    of the parts' boxes (or the object's).

    The centre of mass is the part-volume-weighted centroid, which does not depend on the density when one
    material makes the object. Both are solid, but for an open vessel the KB knows (a bowl: its wall and floor,
    perception.completion.vessel_wall): other hollow objects weigh less than their material filling them.
    """
    if support is not None and know is not None:
        vol, com = hull_mass(completed_parts(obj, support, know))
        return (density * vol if density is not None else None), com
    return box_mass_model(obj, density)


def box_mass_model(obj: PerceivedObject, density: float | None) -> tuple[float | None, np.ndarray]:
    """Mass and centre of mass from the parts' boxes (or the object's) at the category's density: the
    fallback without a support plane.

    A camera sees one side, so the box is the visible extent, and its centre lies towards the camera.
    """
    pieces = [(p.centre, float(np.prod(np.maximum(p.hi - p.lo, 1e-3)))) for p in obj.parts] or \
             [(obj.position, float(np.prod(np.maximum(obj.extent, 1e-3))))]
    vol = sum(v for _c, v in pieces)
    com = sum(c * v for c, v in pieces) / vol
    return (density * vol if density is not None else None), com


def convex_hull(points: np.ndarray) -> np.ndarray | None:
    """The hull's vertices, or the points themselves when they are flat (qhull needs a volume)."""
    if len(points) < 4:
        return None
    try:
        h = ConvexHull(points)
        return points[h.vertices]
    except QhullError:
        return points[:: max(1, len(points) // 64)]
