"""A mesh stated in the knowledge itself (as kb/objects.ttl could state one for a category) is found too."""

from __future__ import annotations

from rdflib import Literal

from affordkb import paths
from affordkb.kb.namespace import AKB
from affordkb.kb.store import knowledge_graph
from affordkb.pose.reference import MeshRegistry


def test_a_category_mesh_in_the_knowledge_is_relative_to_kb_and_inherited(tmp_path):
    kb = knowledge_graph()
    kb.add((AKB.Bottle, AKB.referenceMesh, Literal("meshes/bottle.ply")))
    reg = MeshRegistry(kb)
    assert reg.mesh_for("winebottle0", AKB.WineBottle) == (paths.root() / "kb" / "meshes" / "bottle.ply").resolve()
    # A registry file's own entry wins over the knowledge's.
    (tmp_path / "m.ttl").write_text(f'@prefix akb: <{AKB}> .\nakb:Bottle akb:referenceMesh "b.ply" .\n')
    reg = MeshRegistry(kb, [tmp_path / "m.ttl"])
    assert reg.mesh_for("winebottle0", AKB.WineBottle) == (tmp_path / "b.ply").resolve()
