"""Data association: which detection is which named object.

A detector reports what it sees (a label, a mask); it does not know that the mug in this frame is the task's
``mug_1``, nor that it is the mug tracked a frame ago. That is decided here, from what the robot knows of each
named object: its kind and where it should be (the region the task puts it in, where it was last seen, or
where its track predicts it). One assignment per frame, the cheapest in total distance (Hungarian), within a
gate; a detection no expectation claims is a new object, named by the caller.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from affordkb.perception.frame import RGBDFrame

_FAR = 1e6  # the cost of a pair that may not be matched (a finite stand-in: the solver wants finite costs)


@dataclass(frozen=True)
class Expected:
    """A named object the robot expects to see.

    Args:
        name: Its name (``mug_1``).
        kind: What a detection of it is labelled (a category IRI, or the detector's label); None matches any.
        lo, hi: The world box (x, y, z; a missing axis is unbounded) it should lie in: a task's region, or a
            point (lo == hi) where it was last seen or is predicted. None: anywhere (kind alone decides, after
            every expectation with a box).
        gate: How far (m) outside that box a detection may lie and still be this object.
    """

    name: str
    kind: object = None
    lo: Sequence[float] | None = None
    hi: Sequence[float] | None = None
    gate: float = 0.1

    def distance(self, at: np.ndarray) -> float:
        """How far ``at`` lies outside the expected box (0 inside it; 0 when no box is expected)."""
        if self.lo is None or self.hi is None:
            return 0.0
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        n = min(len(lo), len(at))
        out = np.maximum(0.0, np.maximum(lo[:n] - at[:n], at[:n] - hi[:n]))
        return float(np.linalg.norm(out))


def point(name: str, kind: object, at: Sequence[float], gate: float) -> Expected:
    """An object expected at one point (where it was seen last, where its track says it is now)."""
    return Expected(name, kind, tuple(at), tuple(at), gate)


def associate(kinds: Sequence[object], positions: Sequence[np.ndarray], expected: Sequence[Expected],
              sizes: Sequence[float] | None = None) -> dict[int, str]:
    """Detection index -> expected name, for the detections that are an expected object.

    ``kinds[i]`` and ``positions[i]`` are detection i's kind and world position (the centroid of its points);
    ``sizes[i]`` how far its points reach from that centroid on the table. A region holds an object's origin,
    which may lie that far from the centroid of what the camera sees of it (a cabinet's front), so a region's
    distance is taken less the size; a point's is not (it was a centroid too). A pair matches when the kinds
    agree (or either is None) and the detection lies within the expectation's gate; among the matchings, the
    one of least total distance (then, among expectations with no box, the order given) is taken. Each name
    and each detection is used at most once.
    """
    if not expected or not kinds:
        return {}
    cost = np.full((len(kinds), len(expected)), _FAR)
    for i, (kind, at) in enumerate(zip(kinds, positions)):
        at = np.asarray(at, float)
        size = float(sizes[i]) if sizes is not None else 0.0
        for j, e in enumerate(expected):
            if e.kind is not None and kind is not None and e.kind != kind:
                continue
            # A boxless expectation (kind alone) costs its whole gate: a detection is first the object expected
            # where it lies. Ties (two boxless expectations of one kind) fall to the order given, not to chance.
            if e.lo is None:
                d = e.gate
            elif tuple(e.lo) == tuple(e.hi):
                d = e.distance(at)
            else:
                d = max(0.0, e.distance(at) - size)
            if d <= e.gate:
                cost[i, j] = d + 1e-9 * j
    rows, cols = linear_sum_assignment(cost)
    return {int(i): expected[j].name for i, j in zip(rows, cols) if cost[i, j] < _FAR}


def centroid(frame: RGBDFrame, mask: np.ndarray) -> np.ndarray:
    """Where a detection is: the median of its points (robust to the flying pixels at its rim); far away when it
    has no depth, so that it matches no expectation (and perception reports it)."""
    return placed(frame, mask)[0]


def placed(frame: RGBDFrame, mask: np.ndarray) -> tuple[np.ndarray, float]:
    """A detection's :func:`centroid` and its size: how far its points reach from it on the table (the 95th
    percentile, past the depth's flying pixels)."""
    pts = frame.points(mask) if mask.shape == frame.shape and mask.any() else np.empty((0, 3))
    if not len(pts):
        return np.full(3, 1e3), 0.0
    at = np.median(pts, axis=0)
    return at, float(np.percentile(np.linalg.norm(pts[:, :2] - at[:2], axis=1), 95))


def unclaimed_order(positions: Sequence[np.ndarray], indices: Sequence[int]) -> list[int]:
    """``indices`` in the order new objects are numbered: by position on the table (x, then y), so that the
    names a robot gives what it was not told of do not depend on the order a detector lists them in."""
    return sorted(indices, key=lambda i: (round(float(positions[i][0]), 3), round(float(positions[i][1]), 3)))
