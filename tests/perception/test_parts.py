"""Parts by geometry when the detector gives none: checked against the simulator's part ids."""

import numpy as np
import pytest

from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.perception.frame import RGBDFrame
from affordkb.perception.parts import segment_parts

pytestmark = pytest.mark.slow


def view(scene, seed):
    from affordkb.perception.sources import frame_from_sim
    from affordkb.sim.builtin import builtin_scene
    from affordkb.sim.camera import Cameras
    from affordkb.sim.env import make_env

    layout, target = builtin_scene(scene, seed)
    env = make_env(layout)
    env.settle()
    return frame_from_sim(Cameras(env).render("agentview")), target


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
