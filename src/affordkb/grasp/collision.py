"""Planning-time collision check of the hand at a grasp, along its straight approach and along the lift.

The hand's boxes are tested with python-fcl against every object's convex pieces and against the table
top. A straight motion of a convex box sweeps exactly the hull of the box at both ends, so the approach
and the lift are checked as swept hulls, one per box and segment: nothing between two poses is missed.

The grasped object itself is special: the pads touch it by design, so at the grasp and on the way in
only the palm and the fingers count against it, and it is carried (not hit) during the lift.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import fcl
import numpy as np

from affordkb.geometry.bodies import convex
from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.geometry.sweeps import sweep
from affordkb.grasp.candidate import GraspCandidate
from affordkb.grasp.gripper import PandaHand

TABLE = "table"
PHASES = ("grasp", "approach", "lift")
@dataclass
class _Phase:
    """The hand pieces of one phase: each a box at ``start`` corners swept by ``offset`` (zero: static).

    fcl objects are built only for pieces whose bounding box is near some object (most meet nothing).
    """

    kinds: list[str]
    start: np.ndarray  # (n, 8, 3)
    offset: np.ndarray  # (n, 3)

    def __post_init__(self) -> None:
        end = self.start + self.offset[:, None, :]
        self.lo = np.minimum(self.start.min(axis=1), end.min(axis=1))
        self.hi = np.maximum(self.start.max(axis=1), end.max(axis=1))
        self._objs: dict[int, fcl.CollisionObject] = {}

    def obj(self, i: int) -> fcl.CollisionObject:
        if i not in self._objs:
            self._objs[i] = sweep(self.start[i], self.offset[i])
        return self._objs[i]

    def near(self, bounds: np.ndarray) -> np.ndarray:
        """(pieces, objects) True where a piece's bounding box overlaps an object's (bounds: (objects, 2, 3))."""
        return np.all((self.lo[:, None, :] <= bounds[None, :, 1]) & (self.hi[:, None, :] >= bounds[None, :, 0]),
                      axis=2)


def _manager(objs: list[fcl.CollisionObject]) -> fcl.DynamicAABBTreeCollisionManager:
    m = fcl.DynamicAABBTreeCollisionManager()
    m.registerObjects(objs)
    m.setup()
    return m


def _hits(manager: fcl.DynamicAABBTreeCollisionManager, obj: fcl.CollisionObject) -> bool:
    """True when ``obj`` overlaps any object of the manager (the tree prunes by bounding boxes first)."""
    found = [False]
    req = fcl.CollisionRequest()

    def narrow(o1, o2, _data) -> bool:
        if fcl.collide(o1, o2, req, fcl.CollisionResult()) > 0:
            found[0] = True
        return found[0]  # True stops the traversal

    manager.collide(obj, None, narrow)
    return found[0]


class CollisionChecker:
    """Checks candidates of one scene against its obstacles and table.

    Args:
        obstacles: Object name -> its convex pieces (world frame). The target may be among them; it is
            then treated as the target when checked (see :meth:`check`).
        table_top: Height of the table's top face (m); None: no table.
        hand: The hand (default: the Panda hand).
        bounds: Object name -> (2, 3) lower and upper corner of its pieces, to skip far objects
            before fcl is asked (optional; :meth:`from_geometries` fills it).
        preshape: True: the fingers stay opened to the candidate's width plus the clearance all the way
            in (a pre-shaped hand). False: they travel fully open (``hand.usable_opening``) and close at
            the grasp, as :meth:`affordkb.sim.skills.Skills.pick` does; the closing sweep is checked too.
    """

    def __init__(self, obstacles: dict[str, list[fcl.CollisionObject]], table_top: float | None,
                 hand: PandaHand | None = None, preshape: bool = True,
                 bounds: dict[str, np.ndarray] | None = None, self_margin: float = 0.0):
        self.hand = hand or PandaHand.load()
        # How far the hand may reach into the object it grasps: a perceived object's hull is off by the masks'
        # and the depth's error, and a hand that may not touch it where it is a few millimetres too fat finds
        # no grasp on a mug's handle next to its body. The obstacles keep their full size.
        self.self_margin = self_margin
        self.table_top = table_top
        self.preshape = preshape
        self._managers = {name: _manager(objs) for name, objs in obstacles.items() if objs}
        inf = np.array([[-np.inf] * 3, [np.inf] * 3])
        self._names = list(self._managers)
        self._bounds_array = np.array([(bounds or {}).get(n, inf) for n in self._names], dtype=float).reshape(-1, 2, 3)
        self._target_cache: tuple[int, fcl.DynamicAABBTreeCollisionManager] | None = None

    @classmethod
    def from_geometries(cls, geoms: dict[str, ObjectGeometry], table_top: float | None,
                        hand: PandaHand | None = None, preshape: bool = True,
                        self_margin: float = 0.0) -> CollisionChecker:
        return cls({n: g.obstacle_pieces() for n, g in geoms.items()}, table_top, hand, preshape,
                   bounds={n: g.bounds for n, g in geoms.items()}, self_margin=self_margin)

    # -- the hand along the path -------------------------------------------------------------------
    def phases(self, candidate: GraspCandidate, approach_distance: float = 0.10, lift_height: float = 0.30,
               steps: int = 5) -> dict[str, _Phase]:
        """The hand's pieces per phase: at the grasp, on the approach, on the lift (``steps`` segments each)."""
        steps = max(1, int(steps))
        pose = candidate.pose
        kinds = self.hand.piece_kinds
        closed = candidate.width + self.hand.clearance
        gap = closed if self.preshape else max(closed, self.hand.usable_opening)
        at = self.hand.corners(pose, gap)
        n = len(kinds)
        grasp_k, grasp_c, grasp_o = list(kinds), [at], [np.zeros((n, 3))]
        if gap > closed:  # the fingers close from fully open onto the object: each jaw box sweeps inward
            inward = self.hand.corners(pose, closed) - at
            jaw = [i for i, k in enumerate(kinds) if k != "palm"]
            grasp_k += [kinds[i] for i in jaw]
            grasp_c.append(at[jaw])
            grasp_o.append(inward[jaw, 0])
        grasp = _Phase(grasp_k, np.concatenate(grasp_c), np.concatenate(grasp_o))
        return {"grasp": grasp,
                "approach": self._path(at, -approach_distance * candidate.approach, kinds, steps),
                "lift": self._path(self.hand.corners(pose, closed), np.array([0.0, 0.0, lift_height]), kinds, steps)}

    @staticmethod
    def _path(corners: np.ndarray, offset: np.ndarray, kinds: list[str], steps: int) -> _Phase:
        """Pieces at ``corners`` swept by ``offset`` in ``steps`` straight segments."""
        seg = offset / steps
        start = np.concatenate([corners + seg * k for k in range(steps)])
        return _Phase(kinds * steps, start, np.tile(seg, (len(start), 1)))

    # -- checks ------------------------------------------------------------------------------------
    def _target_manager(self, target: ObjectGeometry) -> fcl.DynamicAABBTreeCollisionManager:
        if target.name in self._managers and not self.self_margin:
            return self._managers[target.name]
        if self._target_cache is None or self._target_cache[0] != id(target):
            pieces = [convex(_shrunk(m.vertices, self.self_margin)) for _p, m in target.all_pieces] \
                if self.self_margin else target.obstacle_pieces()
            self._target_cache = (id(target), _manager(pieces))
        return self._target_cache[1]

    def hits(self, candidate: GraspCandidate, target: ObjectGeometry, approach_distance: float = 0.10,
             lift_height: float = 0.30, steps: int = 5) -> dict[str, list[str]]:
        """Names hit per phase ("grasp", "approach", "lift"); "table" when the hand goes below its top.

        ``steps`` is the number of segments each path is cut into. Every segment is swept exactly, so
        one gives the same answer; more segments only give tighter boxes for skipping far objects.
        """
        target_m = self._target_manager(target)
        out = {}
        for phase, ph in self.phases(candidate, approach_distance, lift_height, steps).items():
            names = set()
            if self.table_top is not None and ph.lo[:, 2].min() < self.table_top:
                names.add(TABLE)  # every piece is convex: its lowest point is a corner
            near = ph.near(np.concatenate([self._bounds_array, target.bounds[None]]))
            for j in np.flatnonzero(near[:, :-1].any(axis=0)):
                name = self._names[j]
                if name == target.name:
                    continue
                if any(_hits(self._managers[name], ph.obj(i)) for i in np.flatnonzero(near[:, j])):
                    names.add(name)
            if phase != "lift" and any(_hits(target_m, ph.obj(i)) for i in np.flatnonzero(near[:, -1])
                                       if ph.kinds[i] != "pad"):
                names.add(target.name)
            out[phase] = sorted(names)
        return out

    def check(self, candidate: GraspCandidate, target: ObjectGeometry, approach_distance: float = 0.10,
              lift_height: float = 0.30, steps: int = 5) -> list[str]:
        """Names the hand hits at the grasp, along the approach from ``approach_distance`` back, and
        along a lift of ``lift_height`` straight up (sorted; empty when the grasp is collision-free)."""
        per_phase = self.hits(candidate, target, approach_distance, lift_height, steps)
        return sorted(set().union(*per_phase.values()))


def annotate(candidates: Iterable[GraspCandidate], checker: CollisionChecker, target: ObjectGeometry,
             approach_distance: float = 0.10, lift_height: float = 0.30, steps: int = 5) -> list[GraspCandidate]:
    """Sets ``collision_free`` and ``collides_with`` on each candidate; returns them (same objects, same order)."""
    out = list(candidates)
    for c in out:
        c.collides_with = checker.check(c, target, approach_distance, lift_height, steps)
        c.collision_free = not c.collides_with
    return out


def _shrunk(vertices: np.ndarray, margin: float) -> np.ndarray:
    """A convex piece's vertices moved ``margin`` toward its centroid (all the way for those nearer): about the
    piece eroded by the margin, enough for a tolerance of millimetres."""
    v = np.asarray(vertices, dtype=float)
    c = v.mean(axis=0)
    d = v - c
    r = np.linalg.norm(d, axis=1, keepdims=True)
    return c + d * np.maximum(0.0, 1.0 - margin / np.maximum(r, 1e-12))
