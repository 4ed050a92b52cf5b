"""Exact overlap tests of many swept boxes against many convex pieces at once (separating axes, in numpy).

A box swept along a straight line is a zonotope: a centre and four generators (the box's three half edges and
half the sweep). Two convex solids are apart exactly when their projections on some axis are apart, and for
a polytope and a zonotope the axes worth trying are finite: the piece's face normals, the zonotope's face
normals (cross products of two generators) and the cross products of a generator with an edge of the piece.
Those tests are a few dot products each, so thousands of box-piece pairs cost a few numpy calls instead of
one fcl object and one Python callback per pair.

A piece with many edge directions (a perceived hull of a hundred points) would need hundreds of edge axes per
pair; for those, the pairs the face axes do not separate go to fcl's GJK instead (:func:`overlaps`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import fcl
import numpy as np

from affordkb.geometry.bodies import convex
from affordkb.geometry.hulls import solid_hull
from affordkb.geometry.sweeps import sweep

# Projections closer than this (m) count as touching: touching is a hit, as a contact would be.
TOUCH = 1e-9
# A cross product shorter than this (of unit vectors) is two parallel directions: no axis of its own.
PARALLEL = 1e-9
# Pieces with more edge directions than this have their last test done by fcl (see the module's note).
MAX_EDGE_AXES = 24
# Box-piece pairs per numpy batch: bounds the memory of the vertex projections.
CHUNK = 4096


@dataclass
class Pieces:
    """Convex pieces ready for batched tests: each padded to the most vertices, faces and edges of any piece
    by repeating its first (a repeated vertex or axis changes no projection)."""

    owner: np.ndarray   # (J,) index of the object each piece is of
    lo: np.ndarray      # (J, 3) bounding box
    hi: np.ndarray
    verts: np.ndarray   # (J, V, 3) hull vertices
    normals: np.ndarray  # (J, F, 3) outward face normals
    dmax: np.ndarray    # (J, F) the face planes' offsets (the largest projection on each normal)
    dmin: np.ndarray    # (J, F) the smallest projection on each normal
    edges: np.ndarray   # (J, E, 3) edge directions (pieces with few of them)
    few_edges: np.ndarray  # (J,) True: the edge axes are tested here; False: by fcl
    shape: np.ndarray   # (J,) index of the piece's shape in shapes: pairs are tested by shape, unpadded
    shapes: list[tuple[int, int, int]]  # (vertices, faces, edge directions) counts
    hulls: list[np.ndarray]
    _fcl: dict[int, fcl.CollisionObject] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.owner)

    def fcl_object(self, j: int) -> fcl.CollisionObject:
        if j not in self._fcl:
            self._fcl[j] = convex(self.hulls[j])
        return self._fcl[j]


def pieces(vertex_sets: list[np.ndarray], owners: list[int]) -> Pieces:
    """Pieces of the convex hulls of vertex sets (solid_hull's: a flat set is given a thickness, as fcl's are)."""
    hulls, normals, dmax, dmin, edges = [], [], [], [], []
    for v in vertex_sets:
        pts, h = solid_hull(v)
        hull = pts[h.vertices]
        n, d = _faces(h.equations)
        hulls.append(hull)
        normals.append(n)
        dmax.append(d)
        dmin.append((hull @ n.T).min(axis=0))
        edges.append(_edge_directions(pts, h))
    if not hulls:
        z3 = np.zeros((0, 1, 3))
        return Pieces(np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3)), z3, z3, np.zeros((0, 1)),
                      np.zeros((0, 1)), z3, np.zeros(0, bool), np.zeros(0, int), [], [])
    few = np.array([len(e) <= MAX_EDGE_AXES for e in edges])
    edges = [e if f else e[:1] for e, f in zip(edges, few)]  # one kept: fcl finishes those (no polytope has one)
    counts = [(len(h), len(n), len(e)) for h, n, e in zip(hulls, normals, edges)]
    shapes = sorted(set(counts))
    return Pieces(np.asarray(owners, dtype=int), np.array([h.min(axis=0) for h in hulls]),
                  np.array([h.max(axis=0) for h in hulls]), _pad(hulls), _pad(normals), _pad(dmax), _pad(dmin),
                  _pad(edges), few, np.array([shapes.index(c) for c in counts]), shapes, hulls)


def _faces(equations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distinct face planes (a flat face is several triangles): unit outward normals and offsets."""
    eq = equations[np.unique(np.round(equations, 9), axis=0, return_index=True)[1]]
    return eq[:, :3], -eq[:, 3]


def _edge_directions(pts: np.ndarray, hull) -> np.ndarray:
    """Directions of the hull's true edges (between two facets that are not coplanar), one per parallel set."""
    t = len(hull.simplices)
    i, k = np.repeat(np.arange(t), 3), np.tile(np.arange(3), t)
    nb = hull.neighbors.ravel()  # the facet across the edge opposite vertex k of facet i
    normals = hull.equations[:, :3]
    # Each edge once (from the facet with the lower index), and not a diagonal inside a flat face.
    keep = (nb > i) & (np.einsum("ij,ij->i", normals[i], normals[nb]) <= 1.0 - 1e-9)
    i, k = i[keep], k[keep]
    d = pts[hull.simplices[i, (k + 1) % 3]] - pts[hull.simplices[i, (k + 2) % 3]]
    if not len(d):
        return np.eye(3)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d *= np.where(d[np.arange(len(d)), np.abs(d).argmax(axis=1)] < 0, -1.0, 1.0)[:, None]  # one sign per line
    return d[np.unique(np.round(d, 9), axis=0, return_index=True)[1]]


def _pad(arrays: list[np.ndarray]) -> np.ndarray:
    n = max(len(a) for a in arrays)
    return np.array([np.concatenate([a, np.repeat(a[:1], n - len(a), axis=0)]) for a in arrays])


def aabb(centres: np.ndarray, gens: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounding boxes of zonotopes: centres (H, 3), generators (H, G, 3)."""
    r = np.abs(gens).sum(axis=1)
    return centres - r, centres + r


def overlaps(centres: np.ndarray, gens: np.ndarray, p: Pieces, h: np.ndarray, j: np.ndarray,
             faces: np.ndarray | None = None) -> np.ndarray:
    """For pairs (zonotope h[k], piece j[k]): True where they overlap or touch. Exact: separating axes for every
    pair, and fcl's GJK for what the face axes leave of pieces with many edges. ``faces``: zonotope_faces(gens),
    when the caller has them already."""
    out = np.zeros(len(h), dtype=bool)
    faces = zonotope_faces(gens) if faces is None else faces
    for s in range(0, len(h), CHUNK):
        out[s:s + CHUNK] = _overlaps(centres, gens, faces, p, h[s:s + CHUNK], j[s:s + CHUNK])
    return out


def zonotope_faces(gens: np.ndarray) -> np.ndarray:
    """(H, 6, 3) each zonotope's face normals, cross products of two of its generators (unit; zero where the
    two are parallel, as a box standing still has no sweep: an axis of zeros separates nothing)."""
    x, y = zip(*[(a, b) for a in range(gens.shape[1]) for b in range(a + 1, gens.shape[1])])
    return _unit(_cross(gens[:, list(x)], gens[:, list(y)]), gens)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products along the last axis (np.cross, without its axis shuffling: it is called per batch)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _unit(axes: np.ndarray, g: np.ndarray) -> np.ndarray:
    """Axes (M, A, 3) scaled to unit length, those shorter than PARALLEL times the generators' scale zeroed."""
    length = np.linalg.norm(axes, axis=2, keepdims=True)
    scale = np.linalg.norm(g, axis=2).max(axis=1)[:, None, None] ** 2 + 1e-30
    return np.where(length > PARALLEL * scale, axes / np.maximum(length, 1e-300), 0.0)


def _overlaps(centres, gens, faces, p: Pieces, h, j) -> np.ndarray:
    hit = np.zeros(len(h), dtype=bool)
    for k, (nv, nf, ne) in enumerate(p.shapes):  # pieces of one shape together, without their padding
        mine = np.flatnonzero(p.shape[j] == k)
        if len(mine):
            hit[mine] = _shape_overlaps(centres[h[mine]], gens[h[mine]], faces[h[mine]], p, j[mine], nv, nf, ne)
    return hit


def _shape_overlaps(c, g, faces, p: Pieces, j, nv: int, nf: int, ne: int) -> np.ndarray:
    """overlaps() of pairs whose pieces have nv vertices, nf faces and ne edge directions."""
    v, n, dmax, dmin = p.verts[j, :nv], p.normals[j, :nf], p.dmax[j, :nf], p.dmin[j, :nf]
    # The piece's face normals: its extent on each is known.
    nt = n.transpose(0, 2, 1)
    zc = (c[:, None, :] @ nt)[:, 0]
    zr = np.abs(g @ nt).sum(axis=1)
    apart = ((zc - zr > dmax + TOUCH) | (zc + zr < dmin - TOUCH)).any(axis=1)
    # The zonotope's face normals.
    live = np.flatnonzero(~apart)
    apart[live] = _apart_on(c[live], g[live], v[live], faces[live])
    # Not apart on any face axis: a corner of either inside the other is a hit (most hits are), and needs no more.
    live = np.flatnonzero(~apart)
    inside = np.zeros(len(c), dtype=bool)
    inside[live] = _corner_inside(c[live], g[live], faces[live], v[live], nt[live], dmax[live])
    # The cross products of a generator and an edge of the piece decide the rest; fcl does, for many edges.
    live = np.flatnonzero(~apart & ~inside)
    if len(live) and p.few_edges[j[0]]:
        gl = g[live]
        ax = _cross(gl[:, :, None, :], p.edges[j[live], None, :ne, :]).reshape(len(live), -1, 3)
        apart[live] = _apart_on(c[live], gl, v[live], _unit(ax, gl))
    elif len(live):
        for k in live:
            apart[k] = not _fcl_hits(c[k], g[k], p.fcl_object(int(j[k])))
    return ~apart


# The zonotope's corners: its centre plus or minus each generator.
_SIGNS = np.array([[a, b, c_, d] for a in (-1, 1) for b in (-1, 1) for c_ in (-1, 1) for d in (-1, 1)], float)


def _corner_inside(c, g, faces, v, nt, dmax) -> np.ndarray:
    """(M,) True where a corner of the zonotope lies in the piece (vertices v, face normals nt as columns, offsets
    dmax), or a vertex of the piece in the zonotope (its face normals bound it: |a.(x - c)| <= sum |g.a| on each):
    the two overlap."""
    corners = c[:, None, :] + _SIGNS @ g  # (M, 16, 3)
    in_piece = ((corners @ nt) <= dmax[:, None, :] + TOUCH).all(axis=2).any(axis=1)
    reach = np.abs(faces @ g.transpose(0, 2, 1)).sum(axis=2)  # (M, 6)
    in_zono = (np.abs((v - c[:, None, :]) @ faces.transpose(0, 2, 1)) <= reach[:, None, :] + TOUCH).all(axis=2)
    return in_piece | in_zono.any(axis=1)


def _apart_on(c, g, v, axes) -> np.ndarray:
    """(M,) True where some of the (unit or zero) axes of each pair separates the zonotope (c, g) from the
    vertices v."""
    proj = axes @ v.transpose(0, 2, 1)  # (M, A, V): batched matrix products, reduced along the last axis
    zc = (axes @ c[:, :, None])[:, :, 0]
    zr = np.abs(axes @ g.transpose(0, 2, 1)).sum(axis=2)
    return ((zc - zr > proj.max(axis=2) + TOUCH) | (zc + zr < proj.min(axis=2) - TOUCH)).any(axis=1)


def _fcl_hits(c: np.ndarray, g: np.ndarray, piece: fcl.CollisionObject) -> bool:
    """fcl's answer for one swept box (centre, generators: three half edges, then half the sweep)."""
    corner0 = c - g[3] - g[0] - g[1] - g[2]
    corners = np.array([corner0 + 2 * (i * g[0] + jj * g[1] + k * g[2])
                        for i in (0, 1) for jj in (0, 1) for k in (0, 1)])
    box = sweep(corners, 2 * g[3])
    return fcl.collide(box, piece, fcl.CollisionRequest(), fcl.CollisionResult()) > 0
