"""Shape completion (perception/completion.py): the table's plane, completed part hulls and the centre of mass.

Synthetic frames are rendered with the repository's z-buffer (pose/render.py): a table (top at z = 0.8) over a
floor (z = 0), objects standing on the table, 1 mm of seeded Gaussian depth noise. The true shapes are known.
The last test perceives a real built-in scene in the simulator.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.perception.completion import (
    SupportPlane,
    complete,
    fit_support,
    perceived_geometry,
    perceived_obstacles,
)
from affordkb.perception.detectors.base import Detection
from affordkb.perception.frame import FrameError, RGBDFrame
from affordkb.perception.objects import box_mass_model, perceive
from affordkb.pose.render import render_depth

SIZE = 160
K = np.array([[140.0, 0.0, SIZE / 2], [0.0, 140.0, SIZE / 2], [0.0, 0.0, 1.0]])
TOP = 0.8  # the table top's height
SIGMA = 0.001  # depth noise (m)


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world pose (OpenCV axes: z along the view, y down) at `eye` looking at `target`."""
    eye, target = np.asarray(eye, dtype=float), np.asarray(target, dtype=float)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, eye
    return T


OBLIQUE = look_at((0.75, 0.0, 1.25), (-0.25, 0.0, TOP))  # like agentview: the table fills the lower image
NEAR = look_at((0.45, 0.0, 1.1), (0.0, 0.0, TOP + 0.05))  # closer, at one object at the origin
ABOVE = look_at((0.0, 0.0, 1.5), (0.0, 0.0, TOP), up=(1.0, 0.0, 0.0))  # straight down


def slab(ex: float, ey: float, top: float, thick: float = 0.02, at=(0.0, 0.0)) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents=(ex, ey, thick))
    m.apply_translation((at[0], at[1], top - thick / 2))
    return m


TABLE = slab(1.0, 0.9, TOP, 0.05, at=(0.15, 0.0))
FLOOR = slab(8.0, 8.0, 0.0)


def standing(mesh: trimesh.Trimesh, xy=(0.0, 0.0)) -> trimesh.Trimesh:
    """A copy of `mesh` moved so that its bottom stands on the table at `xy`."""
    m = mesh.copy()
    m.apply_translation((xy[0] - 0.0, xy[1] - 0.0, TOP - m.bounds[0, 2]))
    return m


def render(meshes: list[trimesh.Trimesh], camera: np.ndarray, seed: int = 0) -> tuple[RGBDFrame, np.ndarray]:
    """The frame of the meshes (world frame) and a label image: 1 + the index of the mesh seen, 0 for none."""
    depths = np.stack([render_depth(m.vertices, m.faces, np.eye(4), K, camera, (SIZE, SIZE)) for m in meshes])
    depths = np.where(depths > 0, depths, np.inf)
    label = np.argmin(depths, axis=0) + 1
    depth = depths.min(axis=0)
    seen = np.isfinite(depth)
    label[~seen] = 0
    noise = np.random.default_rng(seed).normal(0.0, SIGMA, depth.shape)
    depth = np.where(seen, depth + noise, 0.0)
    return RGBDFrame(depth=depth, intrinsics=K, extrinsics=camera), label


@pytest.fixture(scope="module")
def know(kb):
    return CategoryKnowledge(kb)


def cylinder(radius=0.035, height=0.12, xy=(0.0, 0.0)) -> trimesh.Trimesh:
    return standing(trimesh.creation.cylinder(radius=radius, height=height, sections=64), xy)


# -------------------------------------------------------------------------------------------------- support
def test_support_found_under_a_large_object_and_above_the_floor():
    big = standing(trimesh.creation.box(extents=(0.32, 0.55, 0.26)), (0.05, 0.0))
    frame, label = render([TABLE, FLOOR, big], OBLIQUE)
    shares = [float((label == k).mean()) for k in (1, 2, 3)]
    assert shares[2] >= 0.3 and shares[1] > 0.02, shares  # the object covers 30 %, the floor is in view
    for exclude in (None, label == 3):  # without the object's mask too: its top is a smaller horizontal plane
        plane = fit_support(frame, exclude)
        assert abs(plane.z - TOP) < 0.002
        assert plane.normal[2] > np.cos(np.radians(1.0))
        assert plane.inliers > 0.8 * (label == 1).sum()


def test_support_is_seeded():
    frame, label = render([TABLE, FLOOR, cylinder()], OBLIQUE)
    assert fit_support(frame, label == 3) == fit_support(frame, label == 3)


def test_no_horizontal_plane_is_a_frame_error():
    wall = trimesh.creation.box(extents=(0.02, 3.0, 3.0))  # vertical, 1 m in front of a level camera
    frame, _ = render([wall], look_at((1.0, 0.0, 1.0), (0.0, 0.0, 1.0)))
    with pytest.raises(FrameError, match="no support plane"):
        fit_support(frame)
    frame, label = render([TABLE, FLOOR], OBLIQUE)
    with pytest.raises(FrameError, match="no support plane"):
        fit_support(frame, label >= 0)  # everything excluded


def test_support_plane_height_under_a_tilted_plane():
    plane = SupportPlane(z=0.8, normal=(0.1, 0.0, 1.0))
    assert abs(np.linalg.norm(plane.normal) - 1.0) < 1e-12
    assert plane.height(np.array([[0.0, 0.0], [1.0, 0.0]])) == pytest.approx([0.8, 0.7])
    with pytest.raises(ValueError, match="pointing up"):
        SupportPlane(z=0.8, normal=(0.0, 0.0, -1.0))


# -------------------------------------------------------------------------------------------------- completion
def test_half_seen_cylinder_is_completed_by_its_mirror_image():
    r, h, xy = 0.035, 0.12, (0.02, -0.03)
    frame, label = render([TABLE, FLOOR, cylinder(r, h, xy)], NEAR)
    seen = frame.points(label == 3)
    pts = complete(seen, SupportPlane(TOP), round_body=True)
    hull = trimesh.convex.convex_hull(pts)
    truth = np.pi * r ** 2 * h
    assert abs(hull.volume - truth) < 0.15 * truth
    assert np.linalg.norm(hull.center_mass[:2] - xy) < 0.005
    assert abs(hull.center_mass[2] - (TOP + h / 2)) < 0.005
    visible_only = trimesh.convex.convex_hull(seen)  # what the old shape was: half of it, off the axis
    assert visible_only.volume < 0.75 * truth


def test_box_seen_from_above_reaches_the_table():
    box = standing(trimesh.creation.box(extents=(0.08, 0.12, 0.06)))
    frame, label = render([TABLE, FLOOR, box], ABOVE)
    seen = frame.points(label == 3)
    assert seen[:, 2].min() > TOP + 0.05  # only its top is in view
    hull = trimesh.convex.convex_hull(complete(seen, SupportPlane(TOP), round_body=False))
    assert hull.bounds[0, 2] == pytest.approx(TOP, abs=1e-6)
    assert hull.volume == pytest.approx(0.08 * 0.12 * 0.06, rel=0.1)


def test_nothing_below_the_support():
    pts = np.array([[0.0, 0.0, 0.79], [0.01, 0.0, 0.85], [0.0, 0.01, 0.83], [0.01, 0.01, 0.81]])
    out = complete(pts, SupportPlane(TOP), round_body=True)
    assert out[:, 2].min() == pytest.approx(TOP)


# -------------------------------------------------------------------------------------------------- objects
def perceived(know, meshes, parts: dict[str, int], name: str, category, camera=NEAR, seed: int = 0):
    """Render the table and `meshes`, detect the union of the parts' meshes (part name -> index into meshes)
    as one object, and perceive it on the fitted support."""
    frame, label = render([TABLE, FLOOR, *meshes], camera, seed)
    masks = {p: label == k + 3 for p, k in parts.items()}
    mask = np.logical_or.reduce(list(masks.values()))
    support = fit_support(frame, mask)
    det = Detection(label=name.rstrip("0"), mask=mask, score=1.0, name=name, parts=masks)
    obj = perceive(frame, det, name, category, know, {p: AKB[p.capitalize()] for p in parts}, support)
    return obj, support


def test_can_centre_of_mass_within_a_centimetre(know):
    r, h, xy = 0.033, 0.12, (0.0, 0.02)
    obj, support = perceived(know, [cylinder(r, h, xy)], {"body": 0}, "can0", AKB.Can)
    geom = perceived_geometry(obj, support, know)
    truth = np.array([xy[0], xy[1], TOP + h / 2])
    assert set(geom.parts) == {"body"}  # keyed by the part's short name, as the planner asks for it
    assert np.linalg.norm(geom.com - truth) < 0.01
    assert np.allclose(obj.centre_of_mass, geom.com)  # the scene graph writes the same estimate
    old = box_mass_model(obj, know.density(AKB.Can))[1]
    assert np.linalg.norm(geom.com - truth) < np.linalg.norm(old - truth)  # the box of the seen half is off
    vol = np.pi * r ** 2 * h
    assert obj.mass == pytest.approx(know.density(AKB.Can) * vol, rel=0.15)


def test_mug_body_is_mirrored_and_its_handle_is_not(know):
    r, h = 0.04, 0.1
    body = cylinder(r, h)
    handle = standing(trimesh.creation.box(extents=(0.03, 0.015, 0.06)), (0.0, 0.0))
    handle.apply_translation((0.0, 0.05, 0.02))  # out of the wall towards +y, seen from the side
    obj, support = perceived(know, [body, handle], {"body": 0, "handle": 1}, "mug0", AKB.Mug)
    geom = perceived_geometry(obj, support, know)
    assert set(geom.parts) == {"body", "handle"}
    b = geom.parts["body"]
    assert np.linalg.norm(b.center_mass[:2]) < 0.005
    assert b.volume == pytest.approx(np.pi * r ** 2 * h, rel=0.15)
    hv = geom.parts["handle"].vertices
    assert hv[:, 1].min() > r - 0.005  # all on the handle's side: not mirrored through the body's axis
    # nor taken down to the table: the handle is an overhang, and as a slab to the table no gripper closes on it
    assert hv[:, 2].min() > TOP + 0.01


def bowl(r_out=0.06, r_in=0.05, height=0.05, floor=0.008) -> trimesh.Trimesh:
    wall = trimesh.creation.annulus(r_min=r_in, r_max=r_out, height=height, sections=64)
    wall.apply_translation((0.0, 0.0, height / 2))
    base = trimesh.creation.cylinder(radius=r_in + 0.001, height=floor, sections=64)
    base.apply_translation((0.0, 0.0, floor / 2))
    return standing(trimesh.util.concatenate([wall, base]))


def test_an_open_vessel_is_completed_as_a_wall_and_a_floor_not_a_solid(know):
    from affordkb.kb.params import param

    r_out, h = 0.06, 0.05
    obj, support = perceived(know, [bowl(r_out, height=h)], {"body": 0}, "bowl0", AKB.Bowl)
    geom = perceived_geometry(obj, support, know)
    assert len(geom.pieces["body"]) == int(param("vessel_wall_segments")) + 1  # the wall's segments and the floor
    span = np.ptp(geom.bounds[:, :2], axis=0)
    assert np.all(np.abs(span - 2 * r_out) < 0.012)  # the whole circle, the far side too
    # Down the axis the line meets only the floor; across the middle it meets the wall twice, and nothing between.
    down = geom.spans(np.array([0.0, 0.0, TOP + 0.2]), np.array([0.0, 0.0, -1.0]))[0]
    assert len(down) == 1 and 0.2 - down[0].t_in < 0.02  # it enters at the floor's top, under 2 cm
    across = geom.spans(np.array([-0.2, 0.0, TOP + h / 2]), np.array([1.0, 0.0, 0.0]))[0]
    assert len(across) == 2
    wall = know.wall_thickness(AKB.Bowl)
    assert all(s.t_out - s.t_in < wall + 0.004 for s in across)
    # Its centre of mass is the shell's, low in the bowl: a filled puck's would be at half its height.
    assert geom.com[2] - TOP < 0.4 * h
    assert np.linalg.norm(geom.com[:2]) < 0.01


def test_a_round_object_the_kb_does_not_call_a_vessel_stays_one_solid_piece(know):
    assert know.wall_thickness(AKB.Can) is None
    obj, support = perceived(know, [cylinder()], {"body": 0}, "can0", AKB.Can)
    assert len(perceived_geometry(obj, support, know).pieces["body"]) == 1


def test_a_tool_handle_lying_on_the_table_is_completed_down_to_it(know):
    """A camera above sees a lying handle's top and little of its sides: left where its points end, the hull
    floats millimetres above the table and the fingers planned around it would close in the table."""
    handle = standing(trimesh.creation.box(extents=(0.12, 0.02, 0.014)), (-0.06, 0.0))
    blade = standing(trimesh.creation.box(extents=(0.1, 0.025, 0.002)), (0.05, 0.0))
    obj, support = perceived(know, [handle, blade], {"handle": 0, "blade": 1}, "knife0", AKB.Knife, camera=ABOVE)
    hv = perceived_geometry(obj, support, know).parts["handle"].vertices
    assert hv[:, 2].min() == pytest.approx(TOP, abs=0.001)


@pytest.mark.parametrize("size", [(0.08, 0.06, 0.022), (0.05, 0.05, 0.054)])  # a test box; the simulator's
@pytest.mark.parametrize("seed", range(6))
def test_a_lid_is_completed_down_to_its_box_and_the_box_under_the_whole_lid(know, size, seed):
    """Seen from the side, a closed box shows its lid and a strip of its body below it. Taken down to the table,
    the lid became the whole box, every grasp was on the lid, and the full method (which never grasps a lid)
    found none: the KB says a lid rests on its body (akb:restsOn), and the column it hides is the body's. The
    lid is flush with the body, so the body's faces lie on the lid's outline: seen or not by a pixel's noise."""
    ex, ey, h = size
    body = standing(trimesh.creation.box(extents=(ex, ey, h)))
    lid = trimesh.creation.box(extents=(ex, ey, 0.006))
    lid.apply_translation((0.0, 0.0, TOP + h + 0.003))
    obj, support = perceived(know, [body, lid], {"body": 0, "lid": 1}, "box0", AKB.Box, OBLIQUE, seed)
    parts = perceived_geometry(obj, support, know).parts
    lid_z, body_b = parts["lid"].vertices[:, 2], parts["body"].bounds
    assert lid_z.min() > TOP + h - 0.006, "the lid reaches down to the table"
    assert lid_z.max() == pytest.approx(TOP + h + 0.006, abs=0.003)
    assert body_b[0, 2] == pytest.approx(TOP, abs=0.001) and body_b[1, 2] == pytest.approx(TOP + h, abs=0.004)
    # The body spans the lid's footprint: the far side no camera sees is taken as the body's, not left out.
    lid_b = parts["lid"].bounds
    assert (body_b[0, :2] <= lid_b[0, :2] + 0.002).all() and (body_b[1, :2] >= lid_b[1, :2] - 0.002).all()
    assert np.ptp(body_b[:, 0]) > ex - 0.015 and np.ptp(body_b[:, 1]) > ey - 0.015


def test_a_lid_beside_its_box_or_a_rim_around_a_body_rests_on_the_table(know):
    """Only a part seen above another part rests on it (an opened box's lid lies beside it on the table), and
    only where the KB says its class rests on the other's: a plate's rim surrounds its body, and the rim's
    outline, a disc, covers the body's points without the rim resting on it."""
    body = standing(trimesh.creation.box(extents=(0.06, 0.06, 0.04)), (0.0, -0.05))
    lid = standing(trimesh.creation.box(extents=(0.06, 0.06, 0.006)), (0.0, 0.05))
    obj, support = perceived(know, [body, lid], {"body": 0, "lid": 1}, "box0", AKB.Box, OBLIQUE)
    assert perceived_geometry(obj, support, know).parts["lid"].bounds[0, 2] == pytest.approx(TOP, abs=0.001)
    disc = standing(trimesh.creation.cylinder(radius=0.08, height=0.01, sections=64))
    ring = trimesh.creation.annulus(r_min=0.08, r_max=0.1, height=0.012, sections=64)
    ring.apply_translation((0.0, 0.0, TOP + 0.004 + 0.006))
    obj, support = perceived(know, [disc, ring], {"body": 0, "rim": 1}, "plate0", AKB.Plate, OBLIQUE)
    rim = perceived_geometry(obj, support, know).parts["rim"]
    assert rim.bounds[0, 2] == pytest.approx(TOP, abs=0.001)  # as before: dropped to the table, not to a seam


def test_object_without_parts_is_keyed_by_its_name(know):
    obj, support = perceived(know, [cylinder()], {"body": 0}, "can0", AKB.Can)
    obj.parts = []
    geoms = perceived_obstacles([obj], support, know)
    assert set(geoms) == {"can0"} and set(geoms["can0"].parts) == {"can0"}
    assert np.linalg.norm(geoms["can0"].com[:2]) < 0.01


def test_scene_graph_carries_the_support_and_falls_back_without_one(kb):
    from affordkb.perception.scene_graph import SceneGraphBuilder

    builder = SceneGraphBuilder(kb, encoder="lexical")
    frame, label = render([TABLE, FLOOR, cylinder()], NEAR)
    frame = RGBDFrame(depth=frame.depth, intrinsics=K, extrinsics=NEAR, instance_ids=np.where(label == 3, 1, 0),
                      instance_names={1: "can0"})
    g = builder.build(frame)
    assert g.support is not None and abs(g.support.z - TOP) < 0.002
    can = g.objects[0]
    assert np.allclose(can.centre_of_mass, perceived_geometry(can, g.support, builder.know).com)
    no_table = RGBDFrame(depth=np.where(label == 3, frame.depth, 0.0), intrinsics=K, extrinsics=NEAR,
                         instance_ids=frame.instance_ids, instance_names={1: "can0"})
    g = builder.build(no_table)
    assert g.support is None
    assert np.allclose(g.objects[0].centre_of_mass, box_mass_model(g.objects[0], None)[1])


# -------------------------------------------------------------------------------------------------- real scene
def box_iou(a: np.ndarray, b: np.ndarray) -> float:
    inter = np.prod(np.clip(np.minimum(a[1], b[1]) - np.maximum(a[0], b[0]), 0, None))
    return float(inter / (np.prod(a[1] - a[0]) + np.prod(b[1] - b[0]) - inter))


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["mug", "clutter-bottle"])
def test_built_in_scene_target_is_completed(builder, scenes, scene):
    from affordkb.sim.builtin import builtin_scene
    from affordkb.sim.poses import object_geometry

    layout, target = builtin_scene(scene, 0)
    env, frame = scenes.render(layout)
    g = builder.build(frame)
    assert g.support is not None and abs(g.support.z - layout.table_top) < 0.002
    obj = next(o for o in g.objects if o.name == target)
    geom = perceived_geometry(obj, g.support, builder.know)
    truth = object_geometry(env, target)
    assert set(geom.parts) <= set(truth.parts)
    assert box_iou(geom.bounds, truth.bounds) >= 0.5
    assert np.linalg.norm(geom.com - truth.com) < 0.02


def test_a_body_mask_spilling_over_the_handle_leaves_the_handle_graspable(know):
    """A noisy detector's body mask takes in a few pixels of the handle. Mirrored through the body's axis, those
    few points grew the body's hull over the whole handle (a perceived mug 11 cm across, the demo's seed 2), no
    point of the handle was left on the object's surface, and the planner found no handle grasp at all. And the
    handle's mask over the body's wall made a handle 5 cm long, whose 6.5 cm grasp closed on the body (the demo's
    seed 15)."""
    from affordkb.grasp.sampler import sample_antipodal

    r = 0.035
    body = cylinder(r, 0.09)
    handle = standing(trimesh.creation.box(extents=(0.01, 0.026, 0.05)), (0.0, r + 0.011))
    handle.apply_translation((0.0, 0.0, 0.02))  # it hangs off the body's side, clear of the table
    frame, label = render([TABLE, FLOOR, body, handle], NEAR)
    true_body, true_handle = label == 3, label == 4
    ys = np.full(label.shape, np.nan)
    ys[true_handle] = frame.points(true_handle)[:, 1]
    outer = true_handle & (ys > r + 0.02)  # the handle's far end, 2 cm and more out of the body
    assert 5 <= outer.sum() < 0.5 * true_handle.sum()
    yb = np.full(label.shape, np.nan)
    yb[true_body] = frame.points(true_body)[:, 1]
    wall = true_body & (yb > r - 0.008)  # the body's wall beside the handle, in the handle's mask instead
    assert wall.sum() >= 5
    masks = {"body": (true_body & ~wall) | outer, "handle": (true_handle & ~outer) | wall}
    mask = true_body | true_handle
    support = fit_support(frame, mask)
    det = Detection(label="mug", mask=mask, score=1.0, name="mug0", parts=masks)
    obj = perceive(frame, det, "mug0", AKB.Mug, know, {"body": AKB.Body, "handle": AKB.Handle}, support)
    geom = perceived_geometry(obj, support, know)
    reach = np.linalg.norm(geom.parts["body"].vertices[:, :2], axis=1).max()
    assert reach < r + 0.01, f"the body's hull reaches {reach * 100:.1f} cm from its axis (radius {r * 100:.1f} cm)"
    assert sample_antipodal(geom, part="handle", n=300, seed=0), "no grasp of the handle"
    hb = geom.parts["handle"].bounds  # and the body's wall is not the handle's
    assert hb[0, 1] > r - 0.002 and hb[1, 1] < r + 0.011 + 0.013 + 0.005, hb


def test_a_handle_mask_that_is_all_the_bodys_wall_is_kept_as_it_is_not_mended_away(know):
    """A handle seen at its root only (the rest behind the body): its mask holds the body's wall and nothing that
    stands out of the body's circle. Mended, the handle would have no point left, and its hull none to be made of."""
    r = 0.035
    body = cylinder(r, 0.09)
    frame, label = render([TABLE, FLOOR, body], NEAR)
    true_body = label == 3
    yb = np.full(label.shape, np.nan)
    yb[true_body] = frame.points(true_body)[:, 1]
    wall = true_body & (yb > r - 0.01)
    assert wall.sum() >= 8
    det = Detection(label="mug", mask=true_body, score=1.0, name="mug0",
                    parts={"body": true_body & ~wall, "handle": wall})
    support = fit_support(frame, true_body)
    obj = perceive(frame, det, "mug0", AKB.Mug, know, {"body": AKB.Body, "handle": AKB.Handle}, support)
    geom = perceived_geometry(obj, support, know)
    assert set(geom.parts) == {"body", "handle"} and len(geom.parts["handle"].vertices) >= 4
