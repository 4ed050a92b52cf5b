"""Parts by geometry, when the detector has no part masks: the KB's part layout for the category says
which split to look for.

  Body + Neck (bottles)          the neck begins where the horizontal radius about the body's axis
                                 falls below neck_ratio of the body's radius.
  Body + Handle (mugs, cups)     a circle fitted to the points' footprint is the body; points standing
                                 out of it by more than handle_gap are the handle. Only for round
                                 bodies: a basket or a cabinet is left whole.
  Handle + Blade / Head / Tip    along the long horizontal axis, the cut that best splits the
  (tools lying down)             cross-section (height off the support times width) into a thick and a
                                 thin side: a blade or a tip is the thin side, a head the thick one.
  Body alone                     every point.
With part masks from the detector, a round body's mask that spills over the handle's root is mended by a circle
of the body, fitted by perception.completion (:func:`mend_handle`). The thresholds are data in kb/params.ttl.
"""

from __future__ import annotations

import numpy as np
from rdflib import URIRef
from scipy.spatial import cKDTree

from affordkb.kb.namespace import AKB
from affordkb.kb.params import param

MIN_PART_POINTS = 8


def segment_parts(points: np.ndarray, layout: set[URIRef], round_body: bool = True) -> dict[str, np.ndarray]:
    """Boolean masks over `points` by part name ("body", "neck", "handle" ...), for the part classes in
    `layout` (the category's akb:typicalPart). `round_body` says the body is a cylinder (a mug, not a
    basket, whose corners would stand out of a fitted circle). Parts that get too few points are left out."""
    if {AKB.Body, AKB.Neck} <= layout:
        masks = _neck(points)
    elif {AKB.Body, AKB.Handle} <= layout and not layout & {AKB.Blade, AKB.Head, AKB.Tip}:
        masks = _handle_ring(points) if round_body else {"body": np.ones(len(points), bool)}
    elif AKB.Handle in layout and layout & {AKB.Blade, AKB.Head, AKB.Tip}:
        working = next(p for p in (AKB.Blade, AKB.Head, AKB.Tip) if p in layout)
        masks = _tool(points, str(working).split("#")[1].lower(), thin_end=working != AKB.Head)
    elif AKB.Body in layout:
        masks = {"body": np.ones(len(points), bool)}
    else:
        masks = {}
    return {k: m for k, m in masks.items() if m.sum() >= MIN_PART_POINTS}


def _circle(xy: np.ndarray) -> tuple[np.ndarray, float]:
    """Least-squares circle through 2-D points (an arc of a cylinder seen from one side fits well)."""
    a = np.column_stack([2 * xy, np.ones(len(xy))])
    b = (xy ** 2).sum(axis=1)
    (cx, cy, c), *_ = np.linalg.lstsq(a, b, rcond=None)
    return np.array([cx, cy]), float(np.sqrt(max(c + cx ** 2 + cy ** 2, 0.0)))


def _neck(points: np.ndarray) -> dict[str, np.ndarray]:
    z = points[:, 2]
    lo, hi = z.min(), z.max()
    low = points[z < lo + 0.4 * (hi - lo)]
    centre, body_r = _circle(low[:, :2]) if len(low) >= 3 else (points[:, :2].mean(axis=0), 0.0)
    radius = np.linalg.norm(points[:, :2] - centre, axis=1)
    edges = np.linspace(lo, hi, 25)
    neck_from = hi
    for a, b in zip(edges[:-1], edges[1:]):
        band = (z >= a) & (z < b)
        narrow = np.percentile(radius[band], 90) < param("neck_ratio") * body_r if band.sum() >= 3 else False
        if narrow and a > lo + 0.3 * (hi - lo):
            neck_from = a
            break
    neck = z >= neck_from
    return {"body": ~neck, "neck": neck}


def mend_handle(body: np.ndarray, handle: np.ndarray, centre: np.ndarray, radius: float
                ) -> tuple[np.ndarray, np.ndarray]:
    """A round body's and its handle's points from a detector's part masks, mended by the body's circle (``centre``,
    ``radius``) where a mask took in the other part: the handle's points within handle_gap of the circle are the
    body's wall, and the body's points standing out of it by more are the handle's when they touch the handle's
    points (within cluster_voxel), else neither's (a neighbour's edge, taken in by a mask too large).

    Mirrored through the body's axis (perception.completion), a few points of the handle in the body's mask grew
    the body's hull over the whole handle, and no grasp of the handle was left; the body's wall in the handle's
    mask made a handle twice its length, whose grasps closed on the body."""
    limit = radius + param("handle_gap")
    out = np.linalg.norm(body[:, :2] - centre, axis=1) > limit
    wall = np.linalg.norm(handle[:, :2] - centre, axis=1) <= limit
    own, spill = handle[~wall], body[out]
    if len(own) and len(spill):
        touches = cKDTree(own).query(spill, distance_upper_bound=param("cluster_voxel"))[0] < np.inf
        own = np.vstack([own, spill[touches]])
    return np.vstack([body[~out], handle[wall]]), own


def _body_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """The circle of a round body's footprint, fitted on its middle heights (a handle's root and a rim's lip left
    out), then again on the points near the first circle, so that a handle does not pull it out."""
    z = points[:, 2]
    mid = points[(z > np.percentile(z, 20)) & (z < np.percentile(z, 80))]
    centre, r = _circle(mid[:, :2])
    near = np.abs(np.linalg.norm(mid[:, :2] - centre, axis=1) - r) < 0.01
    if near.sum() >= 3:
        centre, r = _circle(mid[near, :2])
    return centre, r


def _handle_ring(points: np.ndarray) -> dict[str, np.ndarray]:
    centre, r = _body_circle(points)
    handle = np.linalg.norm(points[:, :2] - centre, axis=1) > r + param("handle_gap")
    return {"body": ~handle, "handle": handle}


def _tool(points: np.ndarray, working: str, thin_end: bool) -> dict[str, np.ndarray]:
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    w, v = np.linalg.eigh(xy.T @ xy)
    axis = v[:, int(np.argmax(w))]
    s = xy @ axis
    other = xy @ np.array([-axis[1], axis[0]])
    edges = np.linspace(s.min(), s.max(), 21)
    floor = float(points[:, 2].min()) - 1e-3
    section = []
    for a, b in zip(edges[:-1], edges[1:]):
        band = (s >= a) & (s <= b)
        if band.sum() < 2:
            section.append(np.nan)
            continue
        # How high the slice stands off the support: a camera sees a lying tool's top, not its underside.
        section.append(float(points[band, 2].max() - floor) * float(np.ptp(other[band]) + 1e-3))
    sec = np.array(section)
    best, cut = -np.inf, len(sec) // 2
    for k in range(3, len(sec) - 3):  # the cut with the largest difference of mean sections, both sides long
        left, right = sec[:k], sec[k:]
        if np.isnan(left).all() or np.isnan(right).all():
            continue
        d = abs(np.nanmean(left) - np.nanmean(right))
        if d > best:
            best, cut = d, k
    first_thicker = np.nanmean(sec[:cut]) > np.nanmean(sec[cut:])
    first = s < edges[cut]
    working_is_first = first_thicker != thin_end
    work = first if working_is_first else ~first
    return {"handle": ~work, working: work}
