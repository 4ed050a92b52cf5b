"""Our objects' meshes written once to files, as a user registers CAD files, so nothing reads the simulator.

:func:`export_meshes` writes one mesh per object model (its convex pieces in its own frame, joints closed) and a
Turtle file registering each for its instance (``akb:mug0 akb:referenceMesh "mug0.ply"``), which
:class:`~affordkb.pose.reference.MeshRegistry` reads.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import trimesh

from affordkb.geometry.object_geometry import Model, ObjectGeometry
from affordkb.kb.namespace import AKB

REGISTRY_FILE = "meshes.ttl"


def model_mesh(model: Model) -> trimesh.Trimesh:
    """The model's convex pieces as one mesh in the object's frame."""
    geom = ObjectGeometry.from_model(model)
    return trimesh.util.concatenate([m for _p, m in geom.all_pieces])


def export_meshes(models: Iterable[Model], out: str | Path) -> Path:
    """Write ``<name>.ply`` for each model and ``meshes.ttl`` registering them; returns the Turtle file."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    lines = [f"@prefix akb: <{AKB}> .", ""]
    for model in models:
        path = out / f"{model.name}.ply"
        model_mesh(model).export(path)
        lines.append(f'akb:{model.name} akb:referenceMesh "{path.name}" .')
    registry = out / REGISTRY_FILE
    registry.write_text("\n".join(lines) + "\n")
    return registry
