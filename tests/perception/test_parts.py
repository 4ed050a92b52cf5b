"""Parts by geometry when the detector gives none (checked against the simulator's part ids), and part masks mended."""

import numpy as np
import pytest

from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.perception.frame import RGBDFrame
from affordkb.perception.parts import mend_handle, segment_parts


def view(scene, seed):
    from affordkb.perception.sources import frame_from_sim
    from affordkb.sim.builtin import builtin_scene
    from affordkb.sim.camera import Cameras
    from affordkb.sim.env import make_env

    layout, target = builtin_scene(scene, seed)
    env = make_env(layout)
    env.settle()
    return frame_from_sim(Cameras(env).render("agentview")), target


@pytest.mark.slow
@pytest.mark.parametrize("scene, category", [("bottle", "Bottle"), ("knife", "Knife"), ("mug", "Mug")])
@pytest.mark.parametrize("seed", [0, 1])
def test_segmentation_matches_the_true_parts(kb, scene, category, seed):
    frame, obj = view(scene, seed)
    oid = next(k for k, v in frame.instance_names.items() if v == obj)
    mask = frame.instance_ids == oid
    keep = mask & np.isfinite(frame.depth) & (frame.depth > 0)
    pred = segment_parts(frame.points(mask), CategoryKnowledge(kb).parts(AKB[category]))
    truth = {p: (frame.part_ids == pid)[keep] for pid, (o, p) in frame.part_names.items() if o == obj}
    assert set(pred) == set(truth)
    for part in truth:
        iou = (pred[part] & truth[part]).sum() / (pred[part] | truth[part]).sum()
        assert iou > 0.8, (part, iou)


@pytest.mark.slow
def test_builder_segments_parts_when_the_detector_has_none(kb, store, engine, scene_id):
    from affordkb.perception.scene_graph import SceneGraphBuilder, SceneWriter

    frame, _ = view("mug", 0)
    no_parts = RGBDFrame(**{**frame.__dict__, "part_ids": None, "part_names": {}})
    graph = SceneGraphBuilder(kb, encoder="lexical").build(no_parts)
    mug = next(o for o in graph.objects if o.name == "mug0")
    assert {p.cls for p in mug.parts} == {AKB.Handle, AKB.Body}
    SceneWriter(store, scene_id).write(graph)
    assert engine.query("grasp_part(pouring, mug0, P)", scene=scene_id).rows == [{"P": AKB.mug0_handle}]


def test_a_square_body_is_not_split_into_a_handle():
    rng = np.random.default_rng(0)
    box = rng.uniform([-0.08, -0.05, 0.8], [0.08, 0.05, 0.9], (2000, 3))  # a basket's box of points
    assert set(segment_parts(box, {AKB.Body, AKB.Handle, AKB.Rim}, round_body=False)) == {"body"}


def test_what_stands_out_of_a_mugs_body_is_the_handles_where_it_touches_it_and_the_wall_is_the_bodys():
    """Part masks overlap where parts meet: the body's circle says which points are whose. Points standing out of
    it that do not touch the handle (a neighbour's edge in a mask too large) are neither's: given to the handle, a
    sliver 10 cm off made a 15 cm handle whose grasps closed on air (the demo's seed 3)."""
    rng = np.random.default_rng(0)
    a = rng.uniform(-np.pi / 2, np.pi / 2, 400)
    wall = np.column_stack([0.035 * np.cos(a), 0.035 * np.sin(a), rng.uniform(0.8, 0.9, 400)])
    loop = np.column_stack([rng.uniform(0.045, 0.065, 60), rng.uniform(-0.005, 0.005, 60), rng.uniform(0.82, 0.88, 60)])
    root, sliver = loop[:10], loop[:10] + (0.1, 0, 0)  # in the body's mask
    body = np.vstack([wall[:380], root, sliver])
    handle = np.vstack([loop[10:], wall[380:]])  # the handle's mask over 20 points of the wall
    b, h = mend_handle(body, handle, np.zeros(2), 0.035)
    assert len(b) == 400 and len(h) == 60  # the whole wall, the whole loop; the sliver is neither's
    assert np.linalg.norm(b[:, :2], axis=1).max() < 0.036 and h[:, 0].min() > 0.04 and h[:, 0].max() < 0.07
