"""Spatial relations by rule over geometry, with physical priors, and the rules that keep them consistent.

The rules, for objects a and b with world-frame boxes (lo, hi):
  on(a, b)         a's bottom lies within on_gap of b's top, a's footprint centre lies over b's footprint,
                   a is higher, and a is not in b.
  supporting(b, a) on(a, b) and b's top is flat: its top slab covers flat_top_fill of b's footprint.
  in(a, b)         b affords Containing, a's footprint lies within b's (grown by on_gap), a's bottom is
                   above b's bottom and below b's top.
  inside(a, b)     in(a, b) and a's box lies wholly within b's box.
  above(a, b)      a's footprint overlaps b's and a's bottom is higher than b's top by more than on_gap.
  beside(a, b)     their heights overlap, their footprints are at most beside_distance apart and neither is
                   on or in the other (symmetric).
  alignedWith(a,b) beside(a, b) and their long horizontal axes differ by at most align_angle.
  reachableFrom    the object's centre lies between reach_min and reach_max of the robot base.
Consistency: nothing is both on and in (or inside) the same thing: in wins, because a's bottom below b's
top means it went into b; above is dropped where on holds; beside is dropped where on/in/above holds.
"""

from __future__ import annotations

from itertools import permutations

import numpy as np
from rdflib import URIRef

from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.kb.params import param
from affordkb.perception.objects import PerceivedObject

Relation = tuple[str, URIRef, str]  # (subject name, akb property, object name)


def _over(a: PerceivedObject, b: PerceivedObject) -> bool:
    c = a.position[:2]
    return bool(np.all(c >= b.lo[:2]) and np.all(c <= b.hi[:2]))


def _footprint_gap(a: PerceivedObject, b: PerceivedObject) -> float:
    d = np.maximum(0.0, np.maximum(a.lo[:2] - b.hi[:2], b.lo[:2] - a.hi[:2]))
    return float(np.linalg.norm(d))


def _flat_top(b: PerceivedObject, slab: float) -> bool:
    top = b.points[b.points[:, 2] >= b.hi[2] - slab]
    if len(top) < 3:
        return False
    area = float(np.prod(np.maximum(b.extent[:2], 1e-3)))
    cells = np.unique(np.floor(top[:, :2] / 0.01).astype(int), axis=0)  # occupied 1 cm cells
    return len(cells) * 1e-4 / area >= param("flat_top_fill")


def _long_axis(o: PerceivedObject) -> float:
    xy = o.points[:, :2] - o.points[:, :2].mean(axis=0)
    if len(xy) < 3:
        return 0.0
    w, v = np.linalg.eigh(xy.T @ xy)
    axis = v[:, int(np.argmax(w))]
    return float(np.degrees(np.arctan2(axis[1], axis[0])) % 180.0)


def relations(objects: list[PerceivedObject], know: CategoryKnowledge,
              robot_base: np.ndarray | None = None, robot: str = "robot0") -> list[Relation]:
    """The consistent spatial relations among the objects (and to the robot, when its base is given)."""
    gap, near = param("on_gap"), param("beside_distance")
    out: set[Relation] = set()
    inn: set[tuple[str, str]] = set()
    for a, b in permutations(objects, 2):
        fits = np.all(a.lo[:2] >= b.lo[:2] - gap) and np.all(a.hi[:2] <= b.hi[:2] + gap)
        if know.affords(b.category, AKB.Containing) and fits and b.lo[2] - gap <= a.lo[2] < b.hi[2] - gap:
            inn.add((a.name, b.name))
            out.add((a.name, AKB["in"], b.name))
            if np.all(a.lo >= b.lo - gap) and np.all(a.hi <= b.hi + gap):
                out.add((a.name, AKB.inside, b.name))
    on: set[tuple[str, str]] = set()
    for a, b in permutations(objects, 2):
        if (a.name, b.name) in inn or (b.name, a.name) in inn:
            continue
        if _over(a, b) and abs(a.lo[2] - b.hi[2]) <= gap and a.position[2] > b.position[2]:
            on.add((a.name, b.name))
            out.add((a.name, AKB.on, b.name))
            if _flat_top(b, gap):
                out.add((b.name, AKB.supporting, a.name))
    for a, b in permutations(objects, 2):
        pair = (a.name, b.name)
        if pair in on or pair in inn:
            continue
        overlap = np.all(a.lo[:2] <= b.hi[:2]) and np.all(b.lo[:2] <= a.hi[:2])
        if overlap and a.lo[2] > b.hi[2] + gap:
            out.add((a.name, AKB.above, b.name))
    related = {(s, o) for s, _p, o in out} | {(o, s) for s, _p, o in out}
    angle = param("align_angle")
    for a, b in permutations(objects, 2):
        if (a.name, b.name) in related:
            continue
        heights_overlap = a.lo[2] <= b.hi[2] and b.lo[2] <= a.hi[2]
        if heights_overlap and _footprint_gap(a, b) <= near:
            out.add((a.name, AKB.beside, b.name))
            d = abs(_long_axis(a) - _long_axis(b))
            if min(d, 180 - d) <= angle:
                out.add((a.name, AKB.alignedWith, b.name))
    if robot_base is not None:
        lo, hi = param("reach_min"), param("reach_max")
        for o in objects:
            r = float(np.linalg.norm(o.position - robot_base))
            if lo <= r <= hi:
                out.add((o.name, AKB.reachableFrom, robot))
    return sorted(out)
