"""Antipodal grasp sampling over an object's (or one part's) convex pieces.

A surface point p with outward normal n is drawn; the line from p along -n is cut against the object
and every exit point q within the hand's opening is a second contact (the first exit pinches a wall,
a later one spans the whole object). A pair is kept when both normals lie in the friction cone about
the jaw line, which also makes them opposed. Each pair is turned into ``approaches`` grasps whose
approach directions are spread evenly around the closing axis.
"""

from __future__ import annotations

import numpy as np
import trimesh

from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.grasp.candidate import GraspCandidate
from affordkb.grasp.gripper import PandaHand

# Pairs closer than this are a sliver or an edge, not something two pads can squeeze (m).
MIN_WIDTH = 0.002
# Rays that find how far the object reaches back toward the palm are cast from this grid over the palm
# face, as fractions of (contact half-width, palm half-thickness): the fingers' span and the palm's middle.
PALM_GRID = [(fx, fy) for fx in (-1.0, 0.0, 1.0) for fy in (-1.0, 0.0, 1.0)]
CHUNK = 256  # candidates per batch when comparing with every corner of the object


def _basis(axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per closing axis, unit u normal to it and pointing as far down as it can (gravity anchors the
    approaches: straight down and horizontal are the directions that clear tables and tall bodies), and
    v = axis x u. A vertical axis has no such direction and takes a fixed horizontal one."""
    down = np.array([0.0, 0.0, -1.0])
    u = down[None, :] - (axes @ down)[:, None] * axes
    flat = np.linalg.norm(u, axis=1) < 1e-6
    u[flat] = np.cross(axes[flat], [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return u, np.cross(axes, u)


def _pairs(geom: ObjectGeometry, part: str | None, n: int, rng: np.random.Generator, cone: float,
           hand: PandaHand, min_part_samples: int = 0
           ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, str, float]]:
    """Antipodal contact pairs: (p, q, n_p, n_q, part, s_geom)."""
    pts, normals = _surface_points(geom, part, n, rng, min_part_samples)
    lo, hi = geom.bounds
    reach = 2.0 * float(np.linalg.norm(hi - lo)) + 0.01  # start every line outside the object
    dirs = -normals
    spans = geom.spans(pts + normals * reach, dirs)
    # Each line's candidate second contacts (point index, width, exit plane), then the cone test on all at once.
    k_of, widths, planes, part_of = [], [], [], []
    for k, line in enumerate(spans):
        first = next((i for i, s in enumerate(line) if s.t_out > reach), None)
        if first is None or abs(line[first].t_in - reach) > 1e-5:
            continue  # p is on a face inside the object (where two pieces overlap), not on its surface
        part_p = geom.plane(line[first].plane_in)[1]
        if part is not None and part_p != part:
            continue
        for s in line[first:]:
            width = s.t_out - reach
            if not hand.fits(width):
                break
            if width < MIN_WIDTH:
                continue
            k_of.append(k)
            widths.append(width)
            planes.append(s.plane_out)
            part_of.append(part_p)
    if not k_of:
        return []
    k_of, widths = np.array(k_of), np.array(widths)
    n_q, part_q = geom.planes(np.array(planes))
    d = dirs[k_of]
    # Angles of the normals from the jaw line: p's is 0 by construction (the line runs along -n_p).
    # (Row dot products summed as a @ b sums them: the same scores to the last bit, so ties stay ties.)
    a_p = np.arccos(np.clip((-normals[k_of] * d).sum(axis=1), -1.0, 1.0))
    a_q = np.arccos(np.clip((n_q * d).sum(axis=1), -1.0, 1.0))
    worst = np.maximum(a_p, a_q)
    out = []
    for i in np.flatnonzero(worst <= cone):
        if part is not None and part_q[i] != part:
            continue
        k = k_of[i]
        out.append((pts[k], pts[k] + widths[i] * d[i], normals[k], n_q[i], part_of[i], float(1.0 - worst[i] / cone)))
    return out


def _surface_points(geom: ObjectGeometry, part: str | None, n: int, rng: np.random.Generator,
                    min_part_samples: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points drawn evenly over the part's (or the object's) surface with their outward normals; over the
    whole object, each part whose share of the ``n`` is below ``min_part_samples`` gets that many more drawn on
    it alone (drawn after the others: the first ``n`` are the same either way)."""
    names = [part] if part is not None else list(geom.parts)
    mesh = trimesh.util.concatenate([geom.parts[p] for p in names])
    pts, faces = trimesh.sample.sample_surface(mesh, n, seed=int(rng.integers(2**31)))
    normals = [mesh.face_normals[faces]]
    pts = [pts]
    if part is None and len(names) > 1 and min_part_samples > 0:
        total = float(mesh.area) or 1.0
        for p in names:
            m = geom.parts[p]
            if n * float(m.area) / total < min_part_samples:
                extra, f = trimesh.sample.sample_surface(m, min_part_samples, seed=int(rng.integers(2**31)))
                pts.append(extra)
                normals.append(m.face_normals[f])
    return np.vstack(pts), np.vstack(normals)


def _palm_depth(geom: ObjectGeometry, mids: np.ndarray, rots: np.ndarray, widths: np.ndarray,
                hand: PandaHand) -> np.ndarray:
    """How far to back each grasp off along its approach so the palm clears the object (m, capped)."""
    far = 2.0 * float(np.linalg.norm(geom.bounds[1] - geom.bounds[0])) + 0.01
    grid = np.array(PALM_GRID)
    half_y = hand.palm_half_extent[1]
    x, y, z = rots[:, :, 0], rots[:, :, 1], rots[:, :, 2]
    offs = (grid[None, :, 0:1] * (widths[:, None, None] / 2) * x[:, None, :]
            + grid[None, :, 1:2] * half_y * y[:, None, :])  # (cands, grid, 3)
    origins = mids[:, None, :] + offs - far * z[:, None, :]
    t = geom.first_hit(origins.reshape(-1, 3), np.repeat(z, len(grid), axis=0)).reshape(len(mids), len(grid))
    behind = np.where(np.isfinite(t), far - t, -np.inf).max(axis=1)  # how far the object reaches back
    # Corners of the pieces inside the palm's footprint reach it too (a rim or an edge between the rays);
    # in chunks, so that a big fixture's many corners times many candidates stay small in memory.
    verts = geom.vertices
    for s in range(0, len(mids), CHUNK):
        r, m = rots[s:s + CHUNK], mids[s:s + CHUNK]
        rel = verts @ r - (m[:, None, :] @ r)  # (cands, corners, 3): in each grasp's frame
        inside = np.all(np.abs(rel[:, :, :2]) <= hand.palm_half_extent, axis=2)
        behind[s:s + CHUNK] = np.maximum(behind[s:s + CHUNK], np.where(inside, -rel[:, :, 2], -np.inf).max(axis=1))
    need = behind + hand.clearance / 2 - hand.palm_offset
    return np.clip(need, 0.0, hand.max_contact_depth)


def sample_antipodal(geom: ObjectGeometry, part: str | None = None, n: int = 300, seed: int = 0,
                     friction: float = 0.8, approaches: int = 6, hand: PandaHand | None = None,
                     min_part_samples: int = 0, seated: bool = True) -> list[GraspCandidate]:
    """Antipodal grasp candidates on a part (or the whole object), reproducible for a seed.

    Args:
        geom: The object's geometry (world frame).
        part: Part to grasp; both contacts must lie on it. None: anywhere on the object.
        n: Surface points drawn (each gives zero or more contact pairs).
        seed: Seed of the surface draw and of which pairs take the half-step approach set.
        friction: Coefficient of friction; contact normals must lie within atan(friction) of the jaw line.
        approaches: Approach directions per pair, evenly spread around the closing axis from the most
            downward one (or half a step on, for a seeded half of the pairs).
        hand: The hand (default: the Panda hand).
        min_part_samples: Over the whole object, draw at least this many points on each part (see
            :func:`_surface_points`).
        seated: Back every grip site off where the palm would meet the object (see :func:`seat`). False
            leaves them at the contacts' midpoint (``seated`` False on each): a planner seats only those it
            checks, since where the hand sits changes neither the part, the approach nor eq. 3's score.

    Returns:
        Candidates with ids 0..N-1, s_geom = 1 - (largest normal angle / cone half-angle). The grip site
        is at the contacts' midpoint, backed off along the approach (at most ``hand.max_contact_depth``)
        where the palm would otherwise meet the object.
    """
    if part is not None and part not in geom.parts:
        raise KeyError(f"{geom.name} has no part {part!r}; parts: {sorted(geom.parts)}")
    if approaches < 1:
        raise ValueError(f"approaches must be at least 1, got {approaches}")
    hand = hand or PandaHand.load()
    rng = np.random.default_rng(seed)
    cone = float(np.arctan(friction))
    pairs = _pairs(geom, part, n, rng, cone, hand, min_part_samples)
    if not pairs:
        return []
    p, q, n_p, n_q = (np.array([pr[k] for pr in pairs]) for k in range(4))
    widths = np.linalg.norm(q - p, axis=1)
    x = (q - p) / widths[:, None]
    u, v = _basis(x)
    # Half the pairs start at u (straight down where possible), the others half a step on: with an even
    # count the second set holds the two horizontal approaches, and together they cover twice the angles.
    phases = rng.integers(0, 2, size=len(pairs)) * np.pi / approaches
    angles = phases[:, None] + 2 * np.pi * np.arange(approaches)[None, :] / approaches  # (pairs, approaches)
    z = (np.cos(angles)[..., None] * u[:, None, :] + np.sin(angles)[..., None] * v[:, None, :]).reshape(-1, 3)
    xs = np.repeat(x, approaches, axis=0)
    rots = np.stack([xs, np.cross(z, xs), z], axis=2)  # columns: closing, z cross x, approach
    poses = np.tile(np.eye(4), (len(rots), 1, 1))
    poses[:, :3, :3] = rots
    poses[:, :3, 3] = np.repeat((p + q) / 2, approaches, axis=0)
    contacts = np.stack([p, q], axis=1)
    normals = np.stack([n_p, n_q], axis=1)
    out = []
    for i in range(len(rots)):
        k = i // approaches
        out.append(GraspCandidate(id=i, object=geom.name, part=pairs[k][4], pose=poses[i], width=float(widths[k]),
                                  contacts=contacts[k], normals=normals[k], s_geom=pairs[k][5], seated=False))
    if seated:
        seat(geom, out, hand)
    return out


def seat(geom: ObjectGeometry, candidates: list[GraspCandidate], hand: PandaHand | None = None) -> None:
    """Back each unseated candidate's grip site off along its approach where the palm would otherwise meet the
    object (at most ``hand.max_contact_depth``), in place; seated ones are left as they are."""
    todo = [c for c in candidates if not c.seated]
    if not todo:
        return
    hand = hand or PandaHand.load()
    rots = np.array([c.pose[:3, :3] for c in todo])
    mids = np.array([c.midpoint for c in todo])
    depth = _palm_depth(geom, mids, rots, np.array([c.width for c in todo]), hand)
    for c, d, m in zip(todo, depth, mids):
        c.pose[:3, 3] = m - d * c.pose[:3, 2]
        c.seated = True
