"""Planning-time collision checks, compared with an independent check (FCL BVH meshes + point containment)."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import numpy as np  # noqa: E402
import pytest  # noqa: E402
from independent_check import inside as _inside  # noqa: E402
from independent_check import meets as _meets  # noqa: E402

from affordkb.geometry.object_geometry import ObjectGeometry  # noqa: E402
from affordkb.grasp.collision import TABLE, CollisionChecker, annotate  # noqa: E402
from affordkb.grasp.gripper import PandaHand  # noqa: E402
from affordkb.grasp.sampler import sample_antipodal  # noqa: E402
from affordkb.objects import make_object  # noqa: E402
from affordkb.objects.frames import pose_matrix  # noqa: E402
from affordkb.sim.poses import scene_geometries  # noqa: E402

TABLE_TOP = 0.8
APPROACH, LIFT = 0.10, 0.30


# -- an independent check: triangle meshes (BVH) and hull containment, no GJK on fcl.Convex --------------
def independent(candidate, target: ObjectGeometry, geoms: dict[str, ObjectGeometry], hand: PandaHand,
                table_top: float | None) -> list[str]:
    """What the hand hits, built from the hand's corners directly (pre-shaped fingers, one sweep a phase)."""
    gap = candidate.width + hand.clearance
    at = hand.corners(candidate.pose, gap)
    phases = {
        "grasp": [c for c in at],
        "approach": [np.vstack([c, c - APPROACH * candidate.approach]) for c in at],
        "lift": [np.vstack([c, c + [0.0, 0.0, LIFT]]) for c in at],
    }
    names = set()
    for phase, pieces in phases.items():
        if table_top is not None and min(p[:, 2].min() for p in pieces) < table_top:
            names.add(TABLE)
        for name, g in geoms.items():
            if name == target.name:
                if phase == "lift":
                    continue
                pieces_here = [p for p, k in zip(pieces, hand.piece_kinds) if k != "pad"]
            else:
                pieces_here = pieces
            if any(_meets(p, m) for p in pieces_here for _, m in g.all_pieces):
                names.add(name)
    return sorted(names)


# -- a small scene built from models, no simulator ------------------------------------------------------
def _geom(category: str, name: str, xy, yaw: float = 0.0, seed: int = 2, dims=None) -> ObjectGeometry:
    model = make_object(category, name, seed=seed, dims=dims)
    return ObjectGeometry.from_model(model, pose_matrix((xy[0], xy[1], TABLE_TOP), (np.cos(yaw / 2), 0, 0,
                                                                                     np.sin(yaw / 2))))


@pytest.fixture(scope="module")
def bottle() -> ObjectGeometry:
    return _geom("Bottle", "bottle0", (0.0, 0.0))


@pytest.fixture(scope="module")
def side_grasp(bottle):
    """A collision-free body grasp approaching horizontally along +x (the hand comes from -x)."""
    alone = CollisionChecker({}, TABLE_TOP)
    for c in sample_antipodal(bottle, part="body"):
        horizontal = c.approach[0] > 0.97 and abs(c.approach[2]) < 1e-6
        if horizontal and abs(c.midpoint[2] - TABLE_TOP - 0.07) < 0.02 and not alone.check(c, bottle):
            return c
    pytest.fail("no free horizontal body grasp of the bottle")


def test_neighbour_in_the_path_is_hit_and_free_space_is_not(bottle, side_grasp):
    hand = PandaHand.load()
    in_path = _geom("Box", "box0", (-0.21, 0.0), dims={"length": 0.05, "width": 0.05, "height": 0.06})
    far = _geom("Box", "box1", (0.25, 0.25))
    for scene, expected in (({"box0": in_path}, ["box0"]), ({"box1": far}, [])):
        geoms = {"bottle0": bottle, **scene}
        chk = CollisionChecker.from_geometries(geoms, TABLE_TOP)
        assert chk.check(side_grasp, bottle) == expected
        assert independent(side_grasp, bottle, geoms, hand, TABLE_TOP) == expected
    # Beyond the palm at the grasp, the box is hit on the way in only.
    chk = CollisionChecker.from_geometries({"bottle0": bottle, "box0": in_path}, TABLE_TOP)
    per_phase = chk.hits(side_grasp, bottle)
    assert per_phase == {"grasp": [], "approach": ["box0"], "lift": []}


def test_lift_into_something_above_is_hit(bottle, side_grasp):
    """A book held 35 cm over the table (as on a shelf) is in the way of the lift only."""
    book = ObjectGeometry.from_model(make_object("Book", "book0", seed=0),
                                     pose_matrix((0.0, 0.0, TABLE_TOP + 0.35), (1, 0, 0, 0)))
    chk = CollisionChecker.from_geometries({"bottle0": bottle, "book0": book}, TABLE_TOP)
    per_phase = chk.hits(side_grasp, bottle)
    assert per_phase["lift"] == ["book0"] and not per_phase["grasp"] and not per_phase["approach"]


def test_grasp_below_the_table_top_hits_the_table(bottle, side_grasp):
    chk = CollisionChecker({}, TABLE_TOP)
    assert chk.check(side_grasp, bottle) == []
    low = annotate([_moved(side_grasp, (0.0, 0.0, -0.08))], chk, bottle)[0]
    assert TABLE in low.collides_with and low.collision_free is False
    assert TABLE in chk.hits(low, bottle)["grasp"]
    free = annotate([side_grasp], chk, bottle)[0]
    assert free.collision_free is True and free.collides_with == []


def test_target_counts_only_where_palm_or_fingers_go_into_it(bottle, side_grasp):
    chk = CollisionChecker({}, None)
    # Pushed 2 cm further along its approach, the palm enters the body.
    deep = _moved(side_grasp, 0.02 * side_grasp.approach)
    assert chk.hits(deep, bottle)["grasp"] == ["bottle0"]
    # The pads may touch: closing the pre-shape onto the contacts (no clearance) is still clear.
    tight = PandaHand.load()
    tight = PandaHand(tight.boxes, tight.max_opening, tight.usable_opening, 0.0, tight.max_contact_depth)
    assert CollisionChecker({}, None, hand=tight).hits(side_grasp, bottle)["grasp"] == []
    # Carried, the target is never "hit" by the lift.
    assert chk.hits(deep, bottle)["lift"] == []


def test_fully_open_approach_is_checked_too(bottle):
    """As Skills.pick moves: fingers fully open on the way in, closing at the grasp."""
    pre = CollisionChecker({}, TABLE_TOP)
    wide = CollisionChecker({}, TABLE_TOP, preshape=False)
    top_down = [c for c in sample_antipodal(bottle, part="neck") if c.approach[2] < -0.99]
    free = [c for c in top_down if not pre.check(c, bottle)]
    assert free and all(not wide.check(c, bottle) for c in free)  # a thin neck leaves room either way
    phases = wide.phases(free[0])
    pads = [i for i, k in enumerate(phases["grasp"].kinds) if k == "pad"]
    across = phases["grasp"].start[pads[:2]].reshape(-1, 3) @ free[0].closing
    assert np.ptp(across) > PandaHand.load().usable_opening  # the pads stand fully open at the grasp
    # A body grasp clear of everything either way ...
    body = [c for c in sample_antipodal(bottle, part="body") if not pre.check(c, bottle) and not wide.check(c, bottle)]
    assert body
    # ... but a post 3.2 cm beyond a contact stands where only the fully open finger goes.
    c = body[0]
    y = c.pose[:3, 1]
    corners = [c.midpoint + c.closing * (c.width / 2 + 0.032 + dx) + y * dy + c.approach * dz
               for dx in (0.0, 0.002) for dy in (-0.003, 0.003) for dz in (-0.003, 0.003)]
    post = ObjectGeometry.from_points("post", {"post": np.array(corners)}, corners[0])
    assert CollisionChecker.from_geometries({"post": post}, None).check(c, bottle) == []
    assert CollisionChecker.from_geometries({"post": post}, None, preshape=False).check(c, bottle) == ["post"]


def _moved(c, offset):
    import dataclasses

    pose = c.pose.copy()
    pose[:3, 3] += offset
    return dataclasses.replace(c, pose=pose, contacts=c.contacts + offset, collides_with=[])


# -- the simulated clutter scene ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def clutter():
    from affordkb.sim.env import make_env
    from affordkb.sim.scene import clutter_scene

    layout = clutter_scene("Mug", seed=0, count=7)
    env = make_env(layout)
    return env, layout, scene_geometries(env)


@pytest.mark.slow
def test_scene_geometry_is_where_the_simulator_has_it(clutter):
    env, layout, geoms = clutter
    assert len(geoms) == 8 and layout.target in geoms
    for name, g in geoms.items():
        # Every contact geom's centre of the object lies inside one of its convex pieces.
        centres = env.sim.data.geom_xpos[env.object_geom_ids[name]]
        for x in centres:
            assert any(_inside(x[None], piece.vertices, tol=1e-6) for _, piece in g.all_pieces), (name, x)


@pytest.mark.slow
def test_clutter_checks_agree_with_the_independent_check(clutter):
    env, layout, geoms = clutter
    target = geoms[layout.target]
    hand = PandaHand.load()
    chk = CollisionChecker.from_geometries(scene_geometries(env), env.layout.table_top)
    cands = sample_antipodal(target, seed=1)
    rng = np.random.default_rng(0)
    picked = [cands[i] for i in rng.choice(len(cands), size=24, replace=False)]
    results = annotate(picked, chk, target)
    neighbours = set()
    for c in results:
        assert c.collides_with == independent(c, target, geoms, hand, layout.table_top), c.id
        assert chk.check(c, target, steps=1) == c.collides_with  # the sweeps are exact: segments change nothing
        neighbours |= set(c.collides_with) - {TABLE, target.name}
    assert any(c.collision_free for c in annotate(cands, chk, target))
    assert neighbours  # some grasps do run into the clutter


@pytest.mark.slow
def test_checked_together_or_one_by_one_the_answers_are_the_same(clutter):
    """Batches (of BATCH candidates, and across batches) change nothing: each candidate's names are its own."""
    from affordkb.grasp import collision

    env, layout, geoms = clutter
    target = geoms[layout.target]
    chk = CollisionChecker.from_geometries(geoms, env.layout.table_top, preshape=False)
    cands = sample_antipodal(target, seed=2)[: collision.BATCH + 40]
    together = chk.hits_many(cands, target)
    assert together == [chk.hits(c, target, steps=1) for c in cands]
    assert any(any(h.values()) for h in together) and any(not any(h.values()) for h in together)
