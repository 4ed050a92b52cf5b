"""Planning-time collision check of the hand at a grasp, along its straight approach and along the lift.

The hand's boxes are tested against every object's convex pieces and against the table top. A straight
motion of a convex box sweeps exactly the hull of the box at both ends (a zonotope), so the approach and
the lift are checked as swept boxes, one per box and segment: nothing between two poses is missed. The
tests are exact separating-axis tests, many candidates at once (affordkb.geometry.separation; fcl's GJK
for pieces with many edges).

The grasped object itself is special: the pads touch it by design, so at the grasp and on the way in
only the palm and the fingers count against it, and it is carried (not hit) during the lift.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from affordkb.geometry import separation
from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.grasp.candidate import GraspCandidate
from affordkb.grasp.gripper import PandaHand

TABLE = "table"
PHASES = ("grasp", "approach", "lift")
# Candidates per batch: bounds the memory of the box-piece pair tables.
BATCH = 128


@dataclass
class _Phase:
    """The hand pieces of one phase: each a box at ``start`` corners swept by ``offset`` (zero: static)."""

    kinds: list[str]
    start: np.ndarray  # (n, 8, 3)
    offset: np.ndarray  # (n, 3)


class CollisionChecker:
    """Checks candidates of one scene against its obstacles and table.

    Args:
        obstacles: Object name -> its convex pieces as vertex arrays (world frame). The target may be among
            them; it is then treated as the target when checked (see :meth:`hits`).
        table_top: Height of the table's top face (m); None: no table.
        hand: The hand (default: the Panda hand).
        preshape: True: the fingers stay opened to the candidate's width plus the clearance all the way
            in (a pre-shaped hand). False: they travel fully open (``hand.usable_opening``) and close at
            the grasp, as :meth:`affordkb.sim.skills.Skills.pick` does; the closing sweep is checked too.
        self_margin: How far the hand may reach into the object it grasps (m).
    """

    def __init__(self, obstacles: dict[str, list[np.ndarray]], table_top: float | None,
                 hand: PandaHand | None = None, preshape: bool = True, self_margin: float = 0.0):
        self.hand = hand or PandaHand.load()
        # How far the hand may reach into the object it grasps: a perceived object's hull is off by the masks'
        # and the depth's error, and a hand that may not touch it where it is a few millimetres too fat finds
        # no grasp on a mug's handle next to its body. The obstacles keep their full size.
        self.self_margin = self_margin
        self.table_top = table_top
        self.preshape = preshape
        self._names = [n for n, vs in obstacles.items() if len(vs)]
        sets = [(k, np.asarray(v, dtype=float)) for k, n in enumerate(self._names) for v in obstacles[n]]
        self._pieces = separation.pieces([v for _k, v in sets], [k for k, _v in sets])
        self._target_cache: tuple[int, separation.Pieces] | None = None

    @classmethod
    def from_geometries(cls, geoms: dict[str, ObjectGeometry], table_top: float | None,
                        hand: PandaHand | None = None, preshape: bool = True,
                        self_margin: float = 0.0) -> CollisionChecker:
        return cls({n: [m.vertices for _p, m in g.all_pieces] for n, g in geoms.items()}, table_top, hand,
                   preshape, self_margin=self_margin)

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
    def _target_pieces(self, target: ObjectGeometry) -> separation.Pieces:
        if self._target_cache is None or self._target_cache[0] != id(target):
            verts = [_shrunk(m.vertices, self.self_margin) if self.self_margin else m.vertices
                     for _p, m in target.all_pieces]
            self._target_cache = (id(target), separation.pieces(verts, [0] * len(verts)))
        return self._target_cache[1]

    def hits(self, candidate: GraspCandidate, target: ObjectGeometry, approach_distance: float = 0.10,
             lift_height: float = 0.30, steps: int = 5) -> dict[str, list[str]]:
        """Names hit per phase ("grasp", "approach", "lift"); "table" when the hand goes below its top.

        ``steps`` is the number of segments each path is cut into. Every segment is swept exactly, so
        one gives the same answer; more segments only give tighter boxes for skipping far objects.
        """
        return self.hits_many([candidate], target, approach_distance, lift_height, steps)[0]

    def hits_many(self, candidates: list[GraspCandidate], target: ObjectGeometry, approach_distance: float = 0.10,
                  lift_height: float = 0.30, steps: int = 1) -> list[dict[str, list[str]]]:
        """:meth:`hits` of each candidate, the candidates tested together (in batches of BATCH)."""
        out: list[dict[str, list[str]]] = []
        for s in range(0, len(candidates), BATCH):
            out += self._hits_batch(candidates[s:s + BATCH], target, approach_distance, lift_height, steps)
        return out

    def _hits_batch(self, cands: list[GraspCandidate], target: ObjectGeometry, approach_distance: float,
                    lift_height: float, steps: int) -> list[dict[str, list[str]]]:
        centres, gens, cand, phase, pad = self._zonotopes(cands, approach_distance, lift_height, max(1, int(steps)))
        hit: list[dict[str, set[str]]] = [{ph: set() for ph in PHASES} for _ in cands]
        if self.table_top is not None:
            low = centres[:, 2] - np.abs(gens[:, :, 2]).sum(axis=1)  # every piece is convex: its lowest point
            for i, ph in zip(*np.nonzero(_grouped_min(low, cand, phase, len(cands)) < self.table_top)):
                hit[i][PHASES[ph]].add(TABLE)
        lo, hi = separation.aabb(centres, gens)
        faces = separation.zonotope_faces(gens)
        skip = self._names.index(target.name) if target.name in self._names else -1
        for pieces, rows, names in ((self._pieces, np.ones(len(centres), bool), self._names),
                                    (self._target_pieces(target), (phase != 2) & ~pad, [target.name])):
            if not len(pieces):
                continue
            near = rows[:, None] & np.ones(len(pieces), bool)
            for k in range(3):  # one axis at a time: a reduction over a last axis of three is slow
                near &= (lo[:, None, k] <= pieces.hi[None, :, k]) & (hi[:, None, k] >= pieces.lo[None, :, k])
            if names is self._names and skip >= 0:
                near[:, pieces.owner == skip] = False  # the target is checked as the target, below
            h, j = np.nonzero(near)
            found = separation.overlaps(centres, gens, pieces, h, j, faces)
            h, j = h[found], j[found]
            n_owners = int(pieces.owner.max()) + 1
            for key in np.unique((cand[h] * len(PHASES) + phase[h]) * n_owners + pieces.owner[j]).tolist():
                (i, ph), k = divmod(key // n_owners, len(PHASES)), key % n_owners
                hit[i][PHASES[ph]].add(names[k])
        return [{ph: sorted(names) for ph, names in d.items()} for d in hit]

    def _zonotopes(self, cands: list[GraspCandidate], approach_distance: float, lift_height: float, steps: int):
        """Every hand piece of every phase of the candidates as a zonotope: centres (H, 3), generators (H, 4, 3)
        (three half edges, half the sweep), and per piece its candidate, phase index and whether it is a pad."""
        hand = self.hand
        poses = np.array([c.pose for c in cands])
        rot, pos = poses[:, :3, :3], poses[:, :3, 3]
        closed = np.array([c.width for c in cands]) + hand.clearance
        gap = closed if self.preshape else np.maximum(closed, hand.usable_opening)

        def corners(g):  # (B, P, 8, 3) world corners with the pads g apart
            local = hand._base[None] + g[:, None, None, None] * hand._move[None]
            return np.einsum("bpvk,bjk->bpvj", local, rot) + pos[:, None, None, :]

        at, shut = corners(gap), corners(closed)
        kinds = np.array(hand.piece_kinds)
        jaw = kinds != "palm"
        b, n = len(cands), len(kinds)
        parts = [  # (corners (B, n, 8, 3), offsets (B, n, 3), phase, kinds)
            (at, np.zeros((b, n, 3)), 0, kinds),
            (at[:, jaw], (shut - at)[:, jaw, 0], 0, kinds[jaw]),  # closing from fully open (zero if pre-shaped)
        ]
        approach = -approach_distance * poses[:, :3, 2]
        lift = np.broadcast_to([0.0, 0.0, lift_height], (b, 3))
        for k in range(steps):
            parts.append((at + (approach * k / steps)[:, None, None, :],
                          np.repeat((approach / steps)[:, None, :], n, axis=1), 1, kinds))
            parts.append((shut + (lift * k / steps)[:, None, None, :],
                          np.repeat((lift / steps)[:, None, :], n, axis=1), 2, kinds))
        cs, gs, cand, phase, pad = [], [], [], [], []
        for cor, off, ph, kd in parts:
            m = cor.shape[1]
            edges = cor[:, :, [4, 2, 1]] - cor[:, :, :1]
            gs.append(np.concatenate([edges / 2, off[:, :, None, :] / 2], axis=2).reshape(-1, 4, 3))
            cs.append((cor.mean(axis=2) + off / 2).reshape(-1, 3))
            cand.append(np.repeat(np.arange(b), m))
            phase.append(np.full(b * m, ph))
            pad.append(np.tile(kd == "pad", b))
        return (np.concatenate(cs), np.concatenate(gs), np.concatenate(cand), np.concatenate(phase),
                np.concatenate(pad))

    def check(self, candidate: GraspCandidate, target: ObjectGeometry, approach_distance: float = 0.10,
              lift_height: float = 0.30, steps: int = 5) -> list[str]:
        """Names the hand hits at the grasp, along the approach from ``approach_distance`` back, and
        along a lift of ``lift_height`` straight up (sorted; empty when the grasp is collision-free)."""
        per_phase = self.hits(candidate, target, approach_distance, lift_height, steps)
        return sorted(set().union(*per_phase.values()))


def _grouped_min(values: np.ndarray, cand: np.ndarray, phase: np.ndarray, n: int) -> np.ndarray:
    """(n, phases) the least value per candidate and phase (inf where none)."""
    out = np.full((n, len(PHASES)), np.inf)
    np.minimum.at(out, (cand, phase), values)
    return out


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
