"""An object's geometry in the world frame: convex pieces grouped by part, and its centre of mass.

Built from an object model at a pose (``affordkb.objects``; the simulator's adapter places it where the
simulated object is: ``affordkb.sim.poses``), or from a perceived point cloud (one hull per part).
Lines are cut against the convex pieces exactly (each piece is an intersection of half-spaces), which
is what the antipodal sampler casts its rays with: trimesh's ray engine needs rtree or embree, which
this project does not depend on, and on convex pieces the clip is exact and far faster.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import trimesh

from affordkb.geometry.hulls import hull_mesh

# Pieces closer than this along a line count as touching (adjacent primitives meet exactly or overlap).
MERGE_TOL = 1e-6
# A plane this close to parallel with a line neither bounds it from the front nor from the back.
PARALLEL_EPS = 1e-12


@dataclass(frozen=True)
class Span:
    """Where a line is inside the object: t from entry to exit, and the face planes it enters and leaves by."""

    t_in: float
    t_out: float
    plane_in: int
    plane_out: int


class Model(Protocol):
    """What geometry reads of an object model (an :class:`affordkb.objects.ObjectModel`)."""

    name: str

    @property
    def facts(self) -> Any: ...  # its centre of mass: ``facts.com`` (object frame)

    def convex_pieces(self) -> list: ...  # pieces with ``part`` and ``vertices`` (object frame, joints closed)

    def part(self, name: str) -> Any: ...  # a part, with the ``body`` it is on

    def body_transform(self, body: str) -> np.ndarray: ...  # a body's rest pose in the object frame


_HULLS: dict[int, tuple[Model, tuple]] = {}


def _rest_hulls(model: Model) -> tuple:
    """Each convex piece of a model as (part, body, body rest pose, its inverse, hull vertices, hull faces),
    the pieces given with every joint closed; computed once per model (models hold dicts: keyed by id,
    the model kept with its entry so the id stays its own)."""
    hit = _HULLS.get(id(model))
    if hit is not None and hit[0] is model:
        return hit[1]
    if len(_HULLS) > 512:
        _HULLS.clear()
    out = []
    for piece in model.convex_pieces():
        body = model.part(piece.part).body
        rest = model.body_transform(body)
        hull = trimesh.Trimesh(vertices=piece.vertices).convex_hull
        out.append((piece.part, body, rest, np.linalg.inv(rest), np.asarray(hull.vertices), np.asarray(hull.faces)))
    _HULLS[id(model)] = (model, tuple(out))
    return _HULLS[id(model)][1]


@dataclass
class ObjectGeometry:
    """An object's convex pieces (world frame) grouped by part, and its centre of mass.

    Attributes:
        name: The object's name.
        parts: Part name -> the part's pieces concatenated into one mesh (for sampling its surface).
        com: Centre of mass (world, m).
        pieces: Part name -> its convex pieces; default: each connected component of the part's mesh
            (its hull).
    """

    name: str
    parts: dict[str, trimesh.Trimesh]
    com: np.ndarray
    pieces: dict[str, list[trimesh.Trimesh]] | None = None
    _planes: tuple | None = field(default=None, init=False, repr=False)
    _vertices: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.com = np.asarray(self.com, dtype=float)
        if self.pieces is None:
            self.pieces = {p: [c.convex_hull for c in m.split(only_watertight=False)] or [m.convex_hull]
                           for p, m in self.parts.items()}

    # -- construction ------------------------------------------------------------------------------
    @classmethod
    def from_model(cls, model: Model, pose: np.ndarray | None = None,
                   body_poses: dict[str, np.ndarray] | None = None) -> ObjectGeometry:
        """A model's convex pieces placed at a 4x4 world pose (moving bodies at ``body_poses``, world)."""
        pose = np.eye(4) if pose is None else np.asarray(pose, dtype=float)
        grouped: dict[str, list[trimesh.Trimesh]] = {}
        for part, body, rest, rest_inv, vertices, faces in _rest_hulls(model):
            now = (body_poses or {}).get(body, pose @ rest)
            t = now @ rest_inv
            v = vertices @ t[:3, :3].T + t[:3, 3]
            # A rigid motion keeps a convex hull a hull: move the one computed once, do not recompute it.
            grouped.setdefault(part, []).append(trimesh.Trimesh(vertices=v, faces=faces, process=False))
        com = pose[:3, :3] @ np.asarray(model.facts.com) + pose[:3, 3]
        parts = {p: trimesh.util.concatenate(ms) for p, ms in grouped.items()}
        return cls(model.name, parts, com, pieces=grouped)

    @classmethod
    def from_points(cls, name: str, part_points: dict[str, np.ndarray], com) -> ObjectGeometry:
        """One convex hull per part of a perceived point cloud (world frame), as perception makes a part's
        (hulls.hull_mesh: a flat cloud is given a thickness)."""
        hulls = {p: hull_mesh(pts) for p, pts in part_points.items()}
        return cls(name, hulls, com, pieces={p: [h] for p, h in hulls.items()})

    def moved(self, transform: np.ndarray) -> ObjectGeometry:
        """The same object moved rigidly by a 4x4 world transform (where it would be after the motion)."""
        t = np.asarray(transform, dtype=float)

        def move(m: trimesh.Trimesh) -> trimesh.Trimesh:
            return trimesh.Trimesh(vertices=m.vertices @ t[:3, :3].T + t[:3, 3], faces=m.faces, process=False)

        return ObjectGeometry(self.name, {p: move(m) for p, m in self.parts.items()}, t[:3, :3] @ self.com + t[:3, 3],
                              pieces={p: [move(m) for m in ms] for p, ms in self.pieces.items()})

    # -- queries -----------------------------------------------------------------------------------
    @property
    def all_pieces(self) -> list[tuple[str, trimesh.Trimesh]]:
        return [(p, m) for p, ms in self.pieces.items() for m in ms]

    @property
    def vertices(self) -> np.ndarray:
        """Every piece's vertices (computed once: the pieces do not change; moved() makes a new geometry)."""
        if self._vertices is None:
            self._vertices = np.vstack([m.vertices for _, m in self.all_pieces])
        return self._vertices

    @property
    def bounds(self) -> np.ndarray:
        v = self.vertices
        return np.array([v.min(axis=0), v.max(axis=0)])

    def plane(self, index: int) -> tuple[np.ndarray, str]:
        """Outward normal and part name of a face plane returned in a :class:`Span`."""
        normals, _, piece_of, parts = self._plane_table()
        return normals[index], parts[piece_of[index]]

    def planes(self, indices: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """:meth:`plane` of many: (n, 3) outward normals and the part names."""
        normals, _, piece_of, parts = self._plane_table()
        return normals[indices], [parts[i] for i in piece_of[indices]]

    def spans(self, origins: np.ndarray, directions: np.ndarray) -> list[list[Span]]:
        """For each line origin + t * direction (t >= 0), the solid spans of the object along it, in order.

        Each convex piece cuts a line in one interval (the half-space clip); overlapping or touching
        intervals of different pieces merge, so faces inside the object never count as its surface.
        """
        normals, offsets, piece_of, _ = self._plane_table()
        o, d = np.atleast_2d(origins), np.atleast_2d(directions)
        den = d @ normals.T  # (rays, planes)
        num = offsets[None, :] - o @ normals.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        front = np.where(den < -PARALLEL_EPS, t, -np.inf)  # entering through this plane
        back = np.where(den > PARALLEL_EPS, t, np.inf)  # leaving through it
        miss = (np.abs(den) <= PARALLEL_EPS) & (num < 0)  # parallel and outside: the piece is missed
        starts = np.flatnonzero(np.r_[True, piece_of[1:] != piece_of[:-1]])
        ends = np.r_[starts[1:], len(piece_of)]
        n_pieces = len(starts)
        t_in = np.empty((len(o), n_pieces))
        t_out = np.empty_like(t_in)
        f_in = np.empty((len(o), n_pieces), dtype=int)
        f_out = np.empty_like(f_in)
        hit = np.empty((len(o), n_pieces), dtype=bool)
        for k, (s, e) in enumerate(zip(starts, ends)):
            fi, bo = front[:, s:e], back[:, s:e]
            f_in[:, k] = s + fi.argmax(axis=1)
            f_out[:, k] = s + bo.argmin(axis=1)
            t_in[:, k] = fi.max(axis=1)
            t_out[:, k] = bo.min(axis=1)
            hit[:, k] = (t_in[:, k] < t_out[:, k]) & ~miss[:, s:e].any(axis=1) & (t_out[:, k] > 0)
        # Plain Python floats per line: a line meets a handful of pieces, too few for numpy to pay.
        rows = zip(t_in.tolist(), t_out.tolist(), f_in.tolist(), f_out.tolist(), hit.tolist())
        return [_merge(*row) for row in rows]

    def first_hit(self, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """For each line origin + t * direction, the smallest t >= 0 where it enters the object (inf: never)."""
        normals, offsets, piece_of, _ = self._plane_table()
        o, d = np.atleast_2d(origins), np.atleast_2d(directions)
        den = d @ normals.T
        num = offsets[None, :] - o @ normals.T
        with np.errstate(divide="ignore", invalid="ignore"):
            t = num / den
        starts = np.flatnonzero(np.r_[True, piece_of[1:] != piece_of[:-1]])
        t_in = np.maximum.reduceat(np.where(den < -PARALLEL_EPS, t, -np.inf), starts, axis=1)
        t_out = np.minimum.reduceat(np.where(den > PARALLEL_EPS, t, np.inf), starts, axis=1)
        miss = np.logical_or.reduceat((np.abs(den) <= PARALLEL_EPS) & (num < 0), starts, axis=1)
        hit = (t_in < t_out) & (t_out > 0) & ~miss
        return np.where(hit, np.maximum(t_in, 0.0), np.inf).min(axis=1)

    def _plane_table(self):
        """Face planes of every piece: outward normals, offsets, the piece of each plane, piece parts."""
        if self._planes is None:
            normals, offsets, piece_of, parts = [], [], [], []
            for k, (part, m) in enumerate(self.all_pieces):
                # A flat face is several coplanar triangles: one plane each is enough for the clip.
                plane = np.column_stack([m.face_normals, np.einsum("ij,ij->i", m.face_normals, m.triangles[:, 0])])
                plane = plane[np.unique(np.round(plane, 9), axis=0, return_index=True)[1]]
                normals.append(plane[:, :3])
                offsets.append(plane[:, 3])
                piece_of.append(np.full(len(plane), k))
                parts.append(part)
            self._planes = (np.vstack(normals), np.concatenate(offsets), np.concatenate(piece_of), parts)
        return self._planes


def _merge(t_in: list, t_out: list, f_in: list, f_out: list, hit: list) -> list[Span]:
    """One line's pieces' intervals (lists, one entry per piece) merged where they overlap or touch, in order."""
    idx = sorted((k for k, h in enumerate(hit) if h), key=t_in.__getitem__)  # sorted() is stable
    out: list[Span] = []
    for k in idx:
        if out and t_in[k] <= out[-1].t_out + MERGE_TOL:
            last = out[-1]
            if t_out[k] > last.t_out:
                out[-1] = Span(last.t_in, t_out[k], last.plane_in, f_out[k])
            continue
        out.append(Span(t_in[k], t_out[k], f_in[k], f_out[k]))
    return out


def part_hulls(geom: ObjectGeometry) -> list[np.ndarray]:
    """One convex piece per part (its pieces' vertices together), as perception scores eq. 2: a handle's
    hull, not its twenty segments, keeps the distance calls per neighbour to a few."""
    return [np.vstack([m.vertices for m in ms]) for ms in geom.pieces.values()]
