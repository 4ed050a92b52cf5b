"""Object models: registry, parts, KB facts and convex pieces (no physics needed)."""

import fcl
import numpy as np
import pytest

from affordkb.geometry.bodies import fcl_faces
from affordkb.objects import PART_CLASSES, categories, category, make_object

REQUIRED = {
    "Mug": {"Body", "Handle"},
    "Cup": {"Body"},
    "Bottle": {"Body", "Neck"},
    "WineBottle": {"Body", "Neck"},
    "Knife": {"Handle", "Blade"},
    "Hammer": {"Handle", "Head"},
    "Spatula": {"Handle", "Tip"},
    "Screwdriver": {"Handle", "Tip"},
    "Box": {"Body"},
    "Bowl": {"Body"},
    "Plate": {"Body"},
    "Book": {"Body"},
    "Can": {"Body"},
    "Butter": {"Body"},
    "CookieBox": {"Body"},
    "Basket": {"Body", "Handle"},
    "Microwave": {"Body", "Door", "Handle"},
    "Cabinet": {"Body", "Compartment", "Handle"},
    "WineRack": {"Body"},
    "Caddy": {"Body", "Compartment"},
    "CuttingBoard": {"Body"},
}


def test_registry_has_every_required_category_with_its_parts():
    assert set(REQUIRED) <= set(categories())
    for cat, parts in REQUIRED.items():
        facts = make_object(cat).facts
        assert facts.category == cat
        assert parts <= {pc for _, pc in facts.parts}, cat


def test_fixtures_are_flagged():
    assert categories(fixtures=True) == ["Cabinet", "Microwave"]
    assert "Mug" in categories(fixtures=False)


def test_unknown_category_lists_known_ones():
    with pytest.raises(KeyError, match="known: .*Mug"):
        make_object("Spoon")


def test_bad_dimension_and_variant_are_refused():
    with pytest.raises(ValueError, match="no dimension 'girth'"):
        make_object("Mug", dims={"girth": 0.1})
    with pytest.raises(ValueError, match="unknown variant"):
        make_object("Mug", variant="huge")


@pytest.mark.parametrize("cat", categories())
def test_facts_are_consistent(cat):
    m = make_object(cat, seed=3)
    f = m.facts
    assert f.symmetry in ("none", "rotational", "mirror")
    assert all(pc in PART_CLASSES for _, pc in f.parts)
    assert f.mass > 0 and abs(sum(p.mass for p in f.part_facts) - f.mass) < 1e-9
    lo, hi = np.array(f.bbox_lo), np.array(f.bbox_hi)
    assert np.all(lo <= np.array(f.com)) and np.all(np.array(f.com) <= hi)
    assert np.allclose(hi - lo, f.dimensions)
    assert abs(lo[2]) < 1e-9, "object frame origin is on the bottom face"
    pieces = m.convex_pieces()
    assert {p.part for p in pieces} == {p.name for p in m.parts}
    for p in pieces:  # every piece's vertices lie inside the model's (closed-joint) bounding box
        assert np.all(p.vertices.min(axis=0) >= lo - 0.01) and np.all(p.vertices.max(axis=0) <= hi + 0.01)


def test_convex_pieces_work_with_fcl():
    mug = make_object("Mug", seed=0)
    objs = []
    for piece in mug.convex_pieces():
        verts, faces = fcl_faces(piece.vertices)
        objs.append(fcl.CollisionObject(fcl.Convex(verts, len(faces) // 4, faces)))
    manager = fcl.DynamicAABBTreeCollisionManager()
    manager.registerObjects(objs)
    manager.setup()
    # A small box at the handle's outer bar collides; one 20 cm away does not.
    f = mug.facts
    handle_x = f.bbox_hi[0] - 0.005
    at = fcl.Transform(np.array([handle_x, 0, f.dimensions[2] / 2]))
    probe = fcl.CollisionObject(fcl.Box(0.004, 0.004, 0.004), at)
    req = fcl.CollisionRequest()
    data = fcl.CollisionData(request=req)
    manager.collide(probe, data, fcl.defaultCollisionCallback)
    assert data.result.is_collision
    far = fcl.CollisionObject(fcl.Box(0.004, 0.004, 0.004), fcl.Transform(np.array([0.2, 0, 0.05])))
    data = fcl.CollisionData(request=fcl.CollisionRequest())
    manager.collide(far, data, fcl.defaultCollisionCallback)
    assert not data.result.is_collision


def test_seed_gives_novel_but_repeatable_shapes():
    a, b, c = (make_object("Bottle", seed=s).dims for s in (1, 1, 2))
    assert a == b
    assert a != c
    lo, hi = category("Bottle").ranges["height"]
    assert lo <= c["height"] <= hi


def test_variants():
    base = make_object("Box", seed=5)
    slippery = make_object("Box", seed=5, variant="slippery")
    small = make_object("Box", seed=5, variant="small")
    assert slippery.parts[0].material.friction == pytest.approx(base.parts[0].material.friction * 0.1)
    assert small.facts.dimensions[0] == pytest.approx(base.facts.dimensions[0] / 2)
    assert small.facts.mass == pytest.approx(base.facts.mass / 8, rel=0.3)


def test_mug_centre_of_mass_leans_toward_its_handle():
    f = make_object("Mug", seed=0).facts
    assert f.com[0] > 0.001  # handle along +x
    assert abs(f.com[1]) < 1e-9
