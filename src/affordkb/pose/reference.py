"""Reference models an estimator registers observed points to: from a mesh file, or fused from anchors.

Model-based: a mesh registered in the knowledge for the object's instance or category, as a user registers a
CAD file (``akb:referenceMesh``, a path relative to the Turtle file that says it; see :class:`MeshRegistry`).
Model-free: the anchors' points brought into one frame and voxel-downsampled, so an object with no mesh can
still be tracked; its frame is the first anchor's (world axes, origin at that view's centroid).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import small_gicp
import trimesh
from rdflib import Graph, URIRef
from scipy.spatial import ConvexHull, QhullError, cKDTree
from scipy.spatial.distance import pdist

from affordkb import paths
from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.pose.errors import PoseInputError
from affordkb.pose.params import EstimateParams, pose_params

SYMMETRY_KINDS = {AKB.RotationalSymmetry: "rotational", AKB.MirrorSymmetry: "mirror", AKB.NoSymmetry: "none"}
AXIS = np.array([0.0, 0.0, 1.0])  # our objects' symmetry axis is their frame's z (bottles, bowls, cans stand on it)


@dataclass
class Reference:
    """An object's reference: surface points with normals in its own frame, its symmetry and, when from a mesh,
    the mesh (to render it where it is estimated to be)."""

    points: np.ndarray
    source: str  # "mesh:<file>" or "fused:<n anchors>"
    symmetry: str = "none"  # "none", "rotational" (about ``axis``) or "mirror"
    axis: np.ndarray = field(default_factory=lambda: AXIS.copy())
    mesh: trimesh.Trimesh | None = None
    _prepared: dict = field(default_factory=dict, repr=False)

    @property
    def diameter(self) -> float:
        """The largest distance between two of its points (BOP's object diameter)."""
        pts = self.points
        try:
            pts = pts[ConvexHull(pts).vertices]
        except QhullError:
            pass
        return float(pdist(pts).max()) if len(pts) > 1 else 0.0

    def prepared(self, voxel: float):
        """(small_gicp cloud with normals, its KdTree, a scipy tree of its points) at a voxel size, made once."""
        if voxel not in self._prepared:
            cloud, tree = small_gicp.preprocess_points(np.asarray(self.points, dtype=float),
                                                       downsampling_resolution=voxel, num_neighbors=10)
            self._prepared[voxel] = (cloud, tree, cKDTree(self.points))
        return self._prepared[voxel]


def from_mesh(path: str | Path, symmetry: str = "none", params: EstimateParams | None = None) -> Reference:
    """The reference of a mesh file (.ply, .obj, .stl, .glb: what trimesh reads), in the file's frame.

    Points are sampled evenly on the surface; those inside another piece of the mesh (a model made of convex
    pieces has faces inside it) are dropped, since no camera sees them.
    """
    p = params or pose_params().estimate
    path = Path(path)
    if not path.is_file():
        raise PoseInputError(f"mesh file {path} does not exist")
    try:
        mesh = trimesh.load(path, force="mesh", process=False)
    except Exception as e:  # trimesh raises many types for unreadable files
        raise PoseInputError(f"cannot read mesh file {path}: {e}") from None
    if len(mesh.faces) == 0:
        raise PoseInputError(f"mesh file {path} has no faces")
    pts, _ = trimesh.sample.sample_surface(mesh, p.reference_points * 2, seed=0)
    pts = _outside_other_pieces(mesh, pts)[: p.reference_points]
    return Reference(points=np.asarray(pts, dtype=float), source=f"mesh:{path}", symmetry=symmetry, mesh=mesh)


def _outside_other_pieces(mesh: trimesh.Trimesh, pts: np.ndarray, margin: float = 1e-4) -> np.ndarray:
    pieces = mesh.split(only_watertight=False)
    if len(pieces) < 2:
        return pts
    inside = np.zeros(len(pts), dtype=int)
    for piece in pieces:
        normals, origins = piece.face_normals, piece.triangles[:, 0]
        # Inside a convex piece: behind every face's plane by more than the margin (points on its own faces are not).
        depth = np.einsum("nfk,fk->nf", pts[:, None, :] - origins[None], normals)
        inside += (depth < -margin).all(axis=1)
    return pts[inside == 0]


def fused(points_by_view: list[np.ndarray], poses: list[np.ndarray] | None = None, symmetry: str = "none",
          params: EstimateParams | None = None) -> Reference:
    """A model-free reference from observed points (world frame) of several views.

    ``poses`` are the object's 4x4 world poses at each view; without them the views are taken as seen by a
    still object. The frame is the first view's: world axes, origin at its centroid (so ``poses`` are given in
    that frame too: the first is normally the first view's centroid as a translation).
    """
    p = params or pose_params().estimate
    if not points_by_view or all(len(v) == 0 for v in points_by_view):
        raise PoseInputError("no observed points to fuse a reference from")
    if poses is None:
        origin = np.eye(4)
        origin[:3, 3] = np.asarray(points_by_view[0]).mean(axis=0)
        poses = [origin] * len(points_by_view)
    local = [(np.asarray(v) - T[:3, 3]) @ T[:3, :3] for v, T in zip(points_by_view, poses)]
    cloud = small_gicp.voxelgrid_sampling(np.vstack(local).astype(float), p.voxel_m / 2)
    return Reference(points=np.asarray(cloud.points())[:, :3], source=f"fused:{len(points_by_view)}",
                     symmetry=symmetry)


def view_origin(points: np.ndarray) -> np.ndarray:
    """The pose a model-free reference's frame has in the world at its first view (see :func:`fused`)."""
    T = np.eye(4)
    T[:3, 3] = np.asarray(points).mean(axis=0)
    return T


class MeshRegistry:
    """Mesh files registered for instances and categories: ``akb:referenceMesh "file.ply"`` in Turtle files.

    A relative path is relative to the Turtle file. An instance's own mesh wins over its category's, and a
    category inherits its superclasses' (a WineBottle uses a Bottle mesh if it has none of its own).
    """

    def __init__(self, kb: Graph, files: list[str | Path] = ()) -> None:
        self.know = CategoryKnowledge(kb)
        self.meshes: dict[URIRef, Path] = {}
        # Meshes stated in the knowledge itself (kb/*.ttl) are relative to kb/; then each file's, which win.
        self._add(kb, paths.root() / "kb")
        for f in files:
            self.add_file(f)

    def add_file(self, path: str | Path) -> None:
        path = Path(path)
        g = Graph()
        try:
            g.parse(path, format="turtle")
        except Exception as e:  # rdflib's parsers raise many types
            raise PoseInputError(f"cannot read mesh registry {path}: {e}") from None
        self._add(g, path.parent)

    def _add(self, g: Graph, base: Path) -> None:
        for s, o in g.subject_objects(AKB.referenceMesh):
            mesh = Path(str(o))
            self.meshes[URIRef(s)] = mesh if mesh.is_absolute() else (base / mesh).resolve()

    def mesh_for(self, instance: str, category: URIRef | None) -> Path | None:
        """The mesh of an instance (its name, `mug0`) or, failing that, of its category's lineage."""
        if AKB[instance] in self.meshes:
            return self.meshes[AKB[instance]]
        for cls in self.know.lineage(category) if category is not None else ():
            if cls in self.meshes:
                return self.meshes[cls]
        return None

    def symmetry(self, category: URIRef | None) -> str:
        """"rotational", "mirror" or "none", as the knowledge says of the category."""
        sym = self.know.symmetry(category) if category is not None else None
        return SYMMETRY_KINDS.get(sym, "none")

    def reference(self, instance: str, category: URIRef | None, params: EstimateParams | None = None) -> Reference:
        """The model-based reference of an instance; PoseInputError when none is registered."""
        path = self.mesh_for(instance, category)
        if path is None:
            known = ", ".join(sorted(str(k).split("#")[-1] for k in self.meshes)) or "none"
            raise PoseInputError(f"no mesh registered for {instance} or its category (registered: {known})")
        return from_mesh(path, self.symmetry(category), params)
