"""Shapes completed from one view: the table's plane, and the sides of each part the camera does not see.

A camera sees the near side of an object and none of its back or underside, so the convex hull of the
visible points is a shell's front half: its centroid lies towards the camera and its volume is too small.
The planner needs whole shapes (it samples grasps on them and checks the hand against them) and a centre of
mass (eq. 3), so perception completes each part from what the knowledge base says of its category:

1. the support: RANSAC finds the dominant horizontal plane among the pixels no detection claims (the table,
   :func:`fit_support`);
2. a part's points that are not the part are left out: those on the table, and slivers of a neighbour that a
   mask too large took in (:func:`seen_part`);
3. a round part (its category rotationally symmetric, or a mug's or cup's body) standing on its axis is
   mirrored through that axis, a circle fitted on its footprint's rim (:func:`complete`, :func:`axis_centre`);
4. everything is extended straight down to the support: what hides below a seen surface is taken as
   occupied, because objects stand on the table; a part the KB says rests on another (akb:restsOn: a lid on
   its body) is extended down to the seam only, and the column under it is the lower part's (:func:`stacking`);
5. except in an open vessel (the KB gives its category a typical wall thickness, as a bowl's): a round part of
   one is a wall of that thickness around the fitted axis, and its body a floor under it
   (:func:`vessel_wall`). Filled in, a bowl is a solid puck wider than the open hand, with no rim to grasp.

The completed parts (one convex piece per part, a vessel's wall several) give the object's geometry for the
planner (:func:`perceived_geometry`) and its centre of mass, the pieces' volume-weighted centroid: one material of
uniform density per object, as the paper assumes, so the density cancels (a knife's steel blade and wooden
handle do not share one: bench/com_error.py measures what that costs). The thresholds are data in
kb/params.ttl (``support_*``, ``cluster_*``, ``axis_rim_width``, ``upright_max_elongation``, ``stacked_part_*``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import trimesh
from rdflib import URIRef
from scipy.ndimage import label
from scipy.spatial import ConvexHull, QhullError

from affordkb.geometry.hulls import hull_mesh, solid_hull
from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.kb.params import param
from affordkb.perception.frame import FrameError, RGBDFrame
from affordkb.perception.parts import _circle, mend_handle  # the circle part segmentation fits

if TYPE_CHECKING:
    from affordkb.perception.objects import PerceivedObject

# RANSAC draws from its own Generator with this seed: one frame, one plane, run after run.
RANSAC_SEED = 0
# Fewer points than this give no usable hull (as perception.objects.MIN_POINTS).
MIN_POINTS = 8
MAX_CLUSTER_CELLS = 2e7  # a part's cube grid larger than this (150 m^3 of 7.5 mm cubes) is not clustered


@dataclass(frozen=True)
class SupportPlane:
    """The plane the objects stand on, in the world frame.

    Attributes:
        z: Height (m) at which the plane meets the world's vertical axis through the origin; for a level
            table, the table top's height.
        normal: Unit normal, pointing up (a tuple, so that planes compare and hash).
        inliers: Points within support_inlier_distance of the plane when it was fitted (0: not fitted, e.g.
            a plane given by a scene's layout).
    """

    z: float
    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    inliers: int = 0

    def __post_init__(self) -> None:
        n = np.asarray(self.normal, dtype=float)
        if n.shape != (3,) or not np.isfinite(n).all() or n[2] <= 0:
            raise ValueError(f"a support plane's normal must be a finite 3-vector pointing up, got {self.normal}")
        n = n / np.linalg.norm(n)
        object.__setattr__(self, "normal", tuple(float(x) for x in n))
        object.__setattr__(self, "z", float(self.z))

    def height(self, xy: np.ndarray) -> np.ndarray:
        """The plane's z under each (x, y) (the vertical through a point meets the plane there)."""
        nx, ny, nz = self.normal
        xy = np.asarray(xy, dtype=float)
        return self.z - (nx * xy[..., 0] + ny * xy[..., 1]) / nz

    def above(self, points: np.ndarray) -> np.ndarray:
        """Each point's height above the plane, measured vertically (negative below it)."""
        points = np.asarray(points, dtype=float)
        return points[:, 2] - self.height(points[:, :2])


# ---------------------------------------------------------------------------------------------- support plane
def fit_support(frame: RGBDFrame, exclude: np.ndarray | None = None) -> SupportPlane:
    """The largest horizontal plane among the frame's points outside ``exclude`` (the detections' masks).

    RANSAC on a seeded sample of the points: planes through three random points, kept when their normal is
    within support_max_tilt of world +z (walls and object sides are not supports), scored by the points
    within support_inlier_distance; the plane with most inliers (the table: it fills most of an agentview or
    birdview image, while a floor in view is lower and smaller) is refitted by least squares on its inliers.

    Raises:
        FrameError: no horizontal plane holds support_min_share of the points (none is in view, or the
            frame is all objects).
    """
    keep = None if exclude is None else ~np.asarray(exclude, dtype=bool)
    pts = frame.points(keep)
    if len(pts) < 3:
        raise FrameError(f"no support plane: only {len(pts)} points with depth outside the detections")
    rng = np.random.default_rng(RANSAC_SEED)
    sample = pts[rng.choice(len(pts), size=min(len(pts), int(param("support_ransac_points"))), replace=False)]
    normals, offsets = _candidate_planes(sample, rng)
    tol = param("support_inlier_distance")
    counts = _inlier_counts(sample, normals, offsets, tol)
    need = param("support_min_share") * len(sample)
    if not len(counts) or counts.max() < need:
        best = int(counts.max()) if len(counts) else 0
        raise FrameError(f"no support plane: the best horizontal plane (within {param('support_max_tilt'):g} deg of "
                         f"+z) has {best} of {len(sample)} sampled points within {tol * 1e3:g} mm; "
                         f"need {param('support_min_share'):.0%}")
    k = int(np.argmax(counts))
    return _refine(pts, normals[k], offsets[k], tol)


def _candidate_planes(points: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Planes n.p = d through triples of random points, normals up, only those near horizontal."""
    tri = points[rng.integers(0, len(points), size=(int(param("support_ransac_iterations")), 3))]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    length = np.linalg.norm(n, axis=1)
    ok = length > 1e-12  # three collinear points span no plane
    n = n[ok] / length[ok, None]
    n *= np.where(n[:, 2] < 0, -1.0, 1.0)[:, None]
    level = n[:, 2] >= np.cos(np.radians(param("support_max_tilt")))
    n = n[level]
    return n, np.einsum("ij,ij->i", n, tri[ok][level, 0])


def _inlier_counts(points: np.ndarray, normals: np.ndarray, offsets: np.ndarray, tol: float) -> np.ndarray:
    return (np.abs(points @ normals.T - offsets) < tol).sum(axis=0)


def _refine(points: np.ndarray, normal: np.ndarray, offset: float, tol: float) -> SupportPlane:
    """Least squares (the smallest principal axis) on the inliers of one plane, which sharpens a plane through
    three noisy points; the inliers are counted again on the refitted plane."""
    inl = points[np.abs(points @ normal - offset) < tol]
    centre = inl.mean(axis=0)
    n = np.linalg.svd(inl - centre, full_matrices=False)[2][-1]
    n = -n if n[2] < 0 else n
    d = float(n @ centre)
    count = int((np.abs(points @ n - d) < tol).sum())
    return SupportPlane(z=d / n[2], normal=tuple(n), inliers=count)


# ---------------------------------------------------------------------------------------------- completion
def complete(points: np.ndarray, support: SupportPlane, round_body: bool,
             centre: np.ndarray | None = None, drop: bool = True, seam: float | None = None) -> np.ndarray:
    """Points whose convex hull is the part's completed shape: the seen points, their mirror images through
    the vertical axis when the part is round, and (with ``drop``) all of those dropped straight down onto the
    support, or down to ``seam`` when the part rests on another one (:func:`stacking`).

    Args:
        points: The part's visible points (N, 3), world frame.
        support: The plane the object stands on.
        round_body: The part is a solid of revolution about a vertical axis (the KB says its category is
            rotationally symmetric, or it is a mug's or cup's body).
        centre: The axis' (x, y), when the caller fitted it on more points than this part's (a bottle's neck
            shares its body's axis); default: :func:`axis_centre` of these points.
        drop: Extend the part down to the support (every part but a handle: see :func:`completed_parts`).
        seam: World height to extend it down to instead of the support (never above its own lowest points).

    What this gets wrong: the hull is convex and solid, so a hollow mug is filled in (a bowl is not: see
    :func:`vessel_wall`) (its centroid
    sits higher than the shell's, its volume and hence mass are too large); an overhang (a lid's rim, a
    handle's lower bar) is taken to stand on the table; a mug's handle is not round, so only its body is
    mirrored and the handle's hidden side stays missing; an object on a plate or in a basket is extended
    down to the table through its host. Points below the support (noise, a mirrored slant) are clipped to it.
    """
    pts = np.array(points, dtype=float)  # a copy: the clip below must not write into the caller's array
    if round_body and len(pts) >= 3:
        c = axis_centre(pts) if centre is None else np.asarray(centre, dtype=float)
        mirrored = pts.copy()
        mirrored[:, :2] = 2 * c - pts[:, :2]
        pts = np.vstack([pts, mirrored])
    out = pts
    if drop:
        rim = _outline(pts[:, :2])
        base = pts[rim]  # the footprint's outline, dropped: its hull is every point's drop's
        base[:, 2] = support.height(base[:, :2])
        if seam is not None:
            base[:, 2] = np.minimum(np.maximum(base[:, 2], seam), pts[rim, 2])
        out = np.vstack([pts, base])
    out[:, 2] = np.maximum(out[:, 2], support.height(out[:, :2]))
    return out


def _outline(xy: np.ndarray) -> np.ndarray:
    """Indices of the points on the 2-D convex hull of a footprint (all of them when it has no area)."""
    try:
        return ConvexHull(xy).vertices
    except QhullError:
        return np.arange(len(xy))


def off_support(points: np.ndarray, support: SupportPlane) -> np.ndarray:
    """The points standing more than support_inlier_distance above the support.

    A mask a pixel or two too large (a learned detector's) takes in the table around the object, and, beyond
    its top edge in an oblique view, table or floor far behind it: mirrored and hulled, such points would
    blow the shape up. A part with fewer than MIN_POINTS points off the table (a knife's 2 mm blade lying on
    it) keeps all of its points: they are the part, not the table.
    """
    pts = np.asarray(points, dtype=float)
    off = pts[support.above(pts) > param("support_inlier_distance")]
    return off if len(off) >= MIN_POINTS else pts


def main_clusters(points: np.ndarray) -> np.ndarray:
    """The points of the part's main pieces: those in touching cubes of cluster_voxel (26 neighbours), kept by
    piece when the piece holds at least cluster_min_share of the points (and the largest piece always).

    A mask too large by a pixel or two also takes in the silhouette of whatever stands in front of the part
    (its neighbour's edge, centimetres nearer the camera); such a sliver is a small piece apart from the
    part, while a part that an occluder cuts in two keeps both halves. Points closer than cluster_voxel are
    always in one piece, points further apart than 2 sqrt(3) cluster_voxel never join directly.
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) < MIN_POINTS:
        return pts
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) < MIN_POINTS:
        return pts
    span = np.ptp(pts, axis=0) / param("cluster_voxel") + 1
    if float(np.prod(span)) > MAX_CLUSTER_CELLS:
        return pts  # metres across: not one object's part (a hostile frame); no grid that size is allocated
    cell = np.floor((pts - pts.min(axis=0)) / param("cluster_voxel")).astype(int)
    grid = np.zeros(cell.max(axis=0) + 1, dtype=bool)
    grid[tuple(cell.T)] = True
    pieces, _n = label(grid, structure=np.ones((3, 3, 3)))
    piece = pieces[tuple(cell.T)]
    sizes = np.bincount(piece)
    keep = (sizes[piece] >= param("cluster_min_share") * len(pts)) | (piece == np.argmax(sizes))
    return pts[keep]


def round_part(know: CategoryKnowledge, category: URIRef, part_cls: URIRef | None) -> bool:
    """Whether a part (None: the object taken whole) is mirrored through its vertical axis.

    Every part but a handle of a rotationally symmetric category; of a mug or cup (whose handle breaks the
    symmetry, so the KB gives them none), the body only (the rule perception.objects splits parts by).
    """
    if part_cls is not None and know.is_a(part_cls, AKB.Handle):
        return False
    if know.symmetry(category) == AKB.RotationalSymmetry:
        return True
    mug = any(know.is_a(category, c) for c in (AKB.Mug, AKB.Cup))
    return mug and part_cls is not None and know.is_a(part_cls, AKB.Body)


def short_name(obj: PerceivedObject, part_name: str) -> str:
    """`mug0_handle` -> `handle`: parts keyed as the planner and ObjectGeometry.from_model key them."""
    prefix = f"{obj.name}_"
    return part_name[len(prefix):] if part_name.startswith(prefix) else part_name


def completed_parts(obj: PerceivedObject, support: SupportPlane,
                    know: CategoryKnowledge) -> dict[str, list[np.ndarray]]:
    """Each perceived part's completed convex pieces (the points of each) by short name (the object's own name
    when it has no parts: the planner's part_iri takes that for the object itself).

    The round parts share one axis, fitted on the body's footprint when there is a body (a neck's or a
    handle's few points would place it badly), else on the object's; they are mirrored only when that
    footprint is :func:`upright` (a screwdriver is round about its own axis, and lies on the table). A part
    is one piece, except the round parts of an open vessel (:func:`vessel_wall`).
    """
    pieces = [(short_name(obj, p.name), p.cls, p.points) for p in obj.parts] or [(obj.name, None, obj.points)]
    base = seen_part(next((p.points for p in obj.parts if know.is_a(p.cls, AKB.Body)), obj.points), support)
    stands = upright(base)
    centre = axis_centre(base) if stands else None
    wall = know.wall_thickness(obj.category) if stands else None
    seen = {name: seen_part(pts, support) for name, _cls, pts in pieces}
    classes = {name: cls for name, cls, _pts in pieces}
    body = next((n for n, c in classes.items() if c is not None and stands and round_part(know, obj.category, c)
                 and know.is_a(c, AKB.Body)), None)
    handle = next((n for n, c in classes.items() if c is not None and know.is_a(c, AKB.Handle)), None)
    if body is not None and handle is not None and len(seen[body]) >= MIN_POINTS:
        # A mug's: the masks' overlaps are mended by the body's circle, fitted again without the points standing
        # out of it (the handle's root in the body's mask pulls the first fit towards the handle).
        centre, radius = axis_circle(base)
        for _ in range(2):
            inside = base[np.linalg.norm(base[:, :2] - centre, axis=1) <= radius + param("handle_gap")]
            if len(inside) < MIN_POINTS:
                break
            centre, radius = axis_circle(inside)
        mended = mend_handle(seen[body], seen[handle], centre, radius)
        if min(len(m) for m in mended) >= MIN_POINTS:  # else a handle seen at its root only: the masks as they are
            seen[body], seen[handle] = mended
        # The mirror axis of the round parts below is this circle's centre, fitted without the handle's points.
    # A mug's handle is an overhang: taken down to the table it becomes a slab no gripper closes on. A tool's
    # lies on the table, and a camera above sees its top and little of its sides: it is taken down, as every
    # other part is, or the fingers planned around its seen top would close below it, in the table.
    # (A standing round object's handle is a mug's or a cup's, however low it is seen.)
    drop = {name: cls is None or not know.is_a(cls, AKB.Handle) or (not stands and lying(seen[name], support))
            for name, cls, _pts in pieces}
    seams, under = stacking(seen, {n: c for n, c in classes.items() if drop[n]}, know)
    out = {}
    for name, cls, _pts in pieces:
        round_ = stands and round_part(know, obj.category, cls)
        if round_ and wall is not None and len(seen[name]) >= MIN_POINTS:
            # The body (or the object taken whole) stands on the table and holds the floor; a rim is its own band.
            standing = cls is None or know.is_a(cls, AKB.Body)
            out[name] = vessel_wall(seen[name], support, centre, wall, standing)
        else:
            pts = np.vstack([seen[name], *under.get(name, [])])
            out[name] = [complete(pts, support, round_, centre, drop[name], seams.get(name))]
    return out


def stacking(seen: dict[str, np.ndarray], dropped: dict[str, URIRef | None],
             know: CategoryKnowledge) -> tuple[dict[str, float], dict[str, list]]:
    """Which of the `dropped` parts (name -> part class) rest on another of the object: a part whose class the
    KB says rests on the other's (akb:restsOn: a lid on its body), seen above it (:func:`seam_height`). Returns
    the height (the seam) each such part is completed down to, and for each part under one, the upper parts'
    footprints at the seam: the column a lid hides is the body's (seen from the side, a box's body shows a strip
    below its lid, and the rest lies under it). A part resting on several parts rests on the highest seam."""
    seams: dict[str, float] = {}
    under: dict[str, list] = {}
    for upper, upper_cls in dropped.items():
        found = {lower: seam_height(seen[upper], seen[lower]) for lower, lower_cls in dropped.items()
                 if lower != upper and know.rests_on(upper_cls, lower_cls)}
        found = {k: v for k, v in found.items() if v is not None}
        if found:
            lower = max(found, key=found.get)
            seams[upper] = found[lower]
            outline = seen[upper][_outline(seen[upper][:, :2])].copy()
            outline[:, 2] = found[lower]
            under.setdefault(lower, []).append(outline)
    return seams, under


def seam_height(upper: np.ndarray, lower: np.ndarray) -> float | None:
    """The height of the seam between part `lower` and part `upper` resting on it, or None when the points do
    not show `upper` above `lower`.

    `upper` is above `lower` when at least stacked_part_share of `lower`'s points lie under `upper`'s footprint
    (within stacked_part_margin of its outline: a flush lid's body shows its faces right on that outline) and
    below `upper`'s lowest points (their 5th percentile, plus stacked_part_tolerance). The seam is half-way
    between those points' top (95th percentile) and `upper`'s lowest points, neither of which a camera sees
    exactly (a mask's edge pixel goes to either part); when they lie further apart than twice the tolerance,
    `lower`'s top was not seen (a cup's inside from above), and the seam is `upper`'s lowest points.
    """
    if len(upper) < MIN_POINTS or len(lower) < MIN_POINTS:
        return None
    try:
        outline = ConvexHull(upper[:, :2])
    except QhullError:  # all in a line: no footprint
        return None
    outside = (lower[:, :2] @ outline.equations[:, :2].T + outline.equations[:, 2]).max(axis=1)
    bottom, tol = float(np.percentile(upper[:, 2], 5)), param("stacked_part_tolerance")
    hidden = lower[(outside <= param("stacked_part_margin")) & (lower[:, 2] < bottom + tol)]
    if len(hidden) < max(MIN_POINTS, param("stacked_part_share") * len(lower)):
        return None
    top = float(np.percentile(hidden[:, 2], 95))
    return (top + bottom) / 2 if bottom - top <= 2 * tol else bottom


def lying(points: np.ndarray, support: SupportPlane) -> bool:
    """Whether a part lies on the support: nearly all of it (95 % of its points: the depth noise's outliers
    aside) within resting_part_height of it."""
    return len(points) > 0 and float(np.percentile(support.above(points), 95)) <= param("resting_part_height")


def vessel_wall(points: np.ndarray, support: SupportPlane, centre: np.ndarray, wall: float,
                standing: bool) -> list[np.ndarray]:
    """The convex pieces of a round open vessel's part: a wall ``wall`` thick around the vertical axis through
    ``centre``, from the part's lowest seen point (``standing``: from the support, with a floor) to its highest.

    The wall's outer radius is the 95th percentile of the points' distances from the axis: the near wall's
    outside and the far rim's top edge are the farthest points a camera above sees, and the percentile keeps
    the depth noise's outliers out. The floor, inside the wall, reaches up to the lowest point seen near the axis
    (within half the inner radius: the bowl's floor, seen through its opening; from a low view only the far inner
    wall shows, which is not the floor), or is one wall thick when none is seen there. Each wall segment is a prism
    whose outer face is tangent to the circle (kb/params.ttl vessel_wall_segments), so the wall covers the
    circle rather than cutting its chords.
    """
    pts = np.asarray(points, dtype=float)
    c = np.asarray(centre, dtype=float)
    r = np.linalg.norm(pts[:, :2] - c, axis=1)
    outer = float(np.percentile(r, 95))
    inner = max(outer - wall, 0.0)
    top = float(pts[:, 2].max())
    n = int(param("vessel_wall_segments"))
    edges = 2 * np.pi * (np.arange(n + 1) - 0.5) / n
    out_r = outer / np.cos(np.pi / n)

    def ring(radius: float, angles: np.ndarray) -> np.ndarray:
        return c + radius * np.column_stack([np.cos(angles), np.sin(angles)])

    def prism(xy: np.ndarray, z_hi: float) -> np.ndarray:
        lo = support.height(xy) if standing else np.full(len(xy), pts[:, 2].min())
        return np.vstack([np.column_stack([xy, lo]), np.column_stack([xy, np.maximum(np.full(len(xy), z_hi), lo)])])

    pieces = [prism(np.vstack([ring(inner, edges[k:k + 2]), ring(out_r, edges[k:k + 2])]), top) for k in range(n)]
    if standing and inner > 0:  # (a wall as thick as the radius is solid already)
        floor_z = support.height(c) + wall
        seen_floor = pts[r < inner / 2]
        if len(seen_floor):
            floor_z = float(np.clip(seen_floor[:, 2].min(), floor_z, top))
        pieces.append(prism(ring(inner, edges[:-1]), floor_z))  # the wall's inner faces bound it: no overlap
    return pieces


def axis_centre(points: np.ndarray) -> np.ndarray:
    """(x, y) of a round part's vertical axis: the centre of :func:`axis_circle`."""
    return axis_circle(points)[0]


def axis_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """(x, y) of a round part's vertical axis and its radius: a least-squares circle on the rim of its footprint,
    the points within axis_rim_width of the footprint's convex hull.

    A camera above a round part sees its front wall and its top: the top's far edge closes the footprint's
    outline into the whole circle, while the top's inside (a can's lid, a bottle's shoulder step, a mug's
    floor) lies within it and would pull a fit on every point towards the camera.
    """
    xy = points[:, :2]
    try:
        outline = ConvexHull(xy)
    except QhullError:  # all in a line: nothing to tell the rim from
        return _circle(xy)
    inside = -(xy @ outline.equations[:, :2].T + outline.equations[:, 2]).max(axis=1)  # distance to the outline
    rim = xy[inside <= param("axis_rim_width")]
    return _circle(rim if len(rim) >= 3 else xy)


def upright(points: np.ndarray) -> bool:
    """Whether a round part stands on its axis: its footprint is no longer than upright_max_elongation times
    its width (a standing cylinder seen from one side shows a half disc, 2:1 at most; a lying one a strip)."""
    if len(points) < MIN_POINTS:
        return False
    xy = points[:, :2] - points[:, :2].mean(axis=0)
    axes = np.linalg.eigh(xy.T @ xy)[1]
    span = np.ptp(np.percentile(xy @ axes, [2, 98], axis=0), axis=0)  # robust extents, short axis first
    return bool(span[1] <= param("upright_max_elongation") * max(span[0], 1e-6))


def seen_part(points: np.ndarray, support: SupportPlane) -> np.ndarray:
    """A part's points that are the part: off the table (:func:`off_support`), in its main pieces
    (:func:`main_clusters`)."""
    return main_clusters(off_support(points, support))


def hull(points: np.ndarray) -> trimesh.Trimesh:
    """The points' convex hull as a mesh (what the planner samples and checks; geometry.hulls.hull_mesh: flat points
    are first given a thickness)."""
    return hull_mesh(points)


def hull_mass(part_pieces: dict[str, list[np.ndarray]]) -> tuple[float, np.ndarray]:
    """Total volume (m^3) and volume-weighted centroid of the parts' convex pieces (the points of each): the
    centre of mass of one uniform material (where pieces overlap, as a neck's and a body's do at the shoulder,
    that volume counts twice). Computed on qhull's facets directly: a mesh per piece is the planner's to build."""
    vols, cents = zip(*(_volume_centroid(*solid_hull(p)) for ps in part_pieces.values() for p in ps))
    v = np.array(vols)
    return float(v.sum()), (v[:, None] * np.array(cents)).sum(axis=0) / v.sum()


def _volume_centroid(points: np.ndarray, h: ConvexHull) -> tuple[float, np.ndarray]:
    """Volume and centroid of a convex hull, as tetrahedra from an inner point to each facet."""
    tri = points[h.simplices]
    ref = points[h.vertices].mean(axis=0)
    a, b, c = tri[:, 0] - ref, tri[:, 1] - ref, tri[:, 2] - ref
    vol = np.abs(np.einsum("ij,ij->i", a, np.cross(b, c))) / 6
    centre = (tri.sum(axis=1) + ref) / 4
    return float(vol.sum()), (vol[:, None] * centre).sum(axis=0) / vol.sum()


def perceived_geometry(obj: PerceivedObject, support: SupportPlane, know: CategoryKnowledge) -> ObjectGeometry:
    """The object as the planner takes it: the completed convex pieces of each part, keyed by short part name,
    and their centroid as its centre of mass (see :func:`completed_parts` and :func:`hull_mass`)."""
    parts = completed_parts(obj, support, know)
    pieces = {name: [hull(p) for p in ps] for name, ps in parts.items()}
    meshes = {name: ms[0] if len(ms) == 1 else trimesh.util.concatenate(ms) for name, ms in pieces.items()}
    return ObjectGeometry(obj.name, meshes, hull_mass(parts)[1], pieces=pieces)


def perceived_obstacles(objects: list[PerceivedObject], support: SupportPlane,
                        know: CategoryKnowledge) -> dict[str, ObjectGeometry]:
    """Every perceived object's completed geometry, by name (the obstacles of a plan, and its target)."""
    return {o.name: perceived_geometry(o, support, know) for o in objects}
