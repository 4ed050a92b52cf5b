"""Data association (perception/association.py): a perceived run's detector does not say which object it sees;
the robot names its detections from what it was told and what it saw before, never from the simulator's ids."""

from __future__ import annotations

import numpy as np
import pytest

from affordkb.perception.association import Expected, associate, point, unclaimed_order


def test_each_detection_is_the_expected_object_of_its_kind_nearest_to_it():
    at = [np.array([0.30, 0.0, 0.8]), np.array([0.0, 0.0, 0.8])]
    expected = [point("mug_1", "mug", (0.01, 0.0, 0.8), 0.1), point("mug_2", "mug", (0.29, 0.01, 0.8), 0.1)]
    assert associate(["mug", "mug"], at, expected) == {0: "mug_2", 1: "mug_1"}


def test_a_detection_of_another_kind_or_beyond_the_gate_is_no_expected_object():
    expected = [point("mug_1", "mug", (0.0, 0.0, 0.8), 0.1)]
    assert associate(["bowl"], [np.array([0.0, 0.0, 0.8])], expected) == {}
    assert associate(["mug"], [np.array([0.2, 0.0, 0.8])], expected) == {}
    assert associate([None], [np.array([0.05, 0.0, 0.8])], expected) == {0: "mug_1"}  # no label: position decides


def test_a_region_holds_the_origin_so_a_large_objects_centroid_may_lie_outside_it_by_its_size():
    region = Expected("cabinet_1", "cabinet", lo=(0.08, 0.20), hi=(0.12, 0.24), gate=0.05)
    far = np.array([0.10, 0.45, 0.9])  # 0.21 m beyond the region's edge
    assert associate(["cabinet"], [far], [region]) == {}
    assert associate(["cabinet"], [far], [region], sizes=[0.2]) == {0: "cabinet_1"}


def test_an_expectation_by_kind_alone_takes_what_no_placed_expectation_claims():
    expected = [Expected("cup_1", "cup", gate=0.1), point("cup_2", "cup", (0.0, 0.0, 0.8), 0.1)]
    at = [np.array([0.02, 0.0, 0.8]), np.array([0.4, 0.3, 0.8])]
    assert associate(["cup", "cup"], at, expected) == {0: "cup_2", 1: "cup_1"}


def test_new_objects_are_numbered_by_where_they_stand_not_by_the_detectors_order():
    at = {0: np.array([0.2, 0.1, 0.8]), 1: np.array([-0.1, 0.3, 0.8]), 2: np.array([-0.1, -0.2, 0.8])}
    assert unclaimed_order(at, [0, 1, 2]) == [2, 1, 0]
    assert unclaimed_order(at, [2, 0, 1]) == [2, 1, 0]


# -- on the simulator: the suite's scenes ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def builder():
    from affordkb.kb.store import knowledge_graph
    from affordkb.perception.scene_graph import SceneGraphBuilder
    from affordkb.sim.params import ROBOT_BASE

    return SceneGraphBuilder(knowledge_graph(), encoder="lexical", robot_base=ROBOT_BASE)


@pytest.mark.slow
@pytest.mark.parametrize(("task", "seed"), [("pick_from_clutter", 0), ("pick_from_clutter", 3),
                                            ("bowl_near_cookie_box_to_plate", 1), ("box_and_butter_in_basket", 2),
                                            ("put_mug_in_microwave", 0)])
def test_a_perceived_scene_graph_names_the_tasks_objects_as_they_are(builder, task, seed):
    """Judged against the segmentation (outside the decisions): every object the task names that the graph holds
    is the object of that name, and no detection the perceived detector gives carries a name; a second look
    names everything as the first did."""
    from affordkb.perception.sources import frame_from_sim
    from affordkb.pipeline import Pipeline
    from affordkb.tasks.scenes import layout_from_spec
    from affordkb.tasks.suite import load_task

    ts = layout_from_spec(load_task(task), seed)
    p = Pipeline(f"assoc-{task}", seed=seed, layout=ts.layout, target=ts.target, builder=builder)
    try:
        p.reset()
        graph = p.perceive(target=ts.target)
        truth = frame_from_sim(p.camera_rig().render(p.camera))
        assert all(d.name is None for d in p.detector().detect(truth))
        told = {t.name for t in ts.layout.told}
        assert ts.target in told
        def really(o):  # the simulator's instance under most of the object's mask
            ids, n = np.unique(truth.instance_ids[o.mask], return_counts=True)
            return truth.instance_names.get(int(ids[np.argmax(n)]))

        named = 0
        first = {o.name: really(o) for o in graph.objects}
        for name, instance in first.items():
            if name in told or instance in told:
                assert name == instance, f"the graph's {name} is {instance}"
                named += 1
        assert named >= 2
        # Looked at again, each object is the one the last look showed there, distractors too (a detection the
        # first look's noise dropped is a new name).
        again = {o.name: really(o) for o in p.perceive(target=ts.target).objects}
        assert {n: i for n, i in again.items() if n in first} == {n: i for n, i in first.items() if n in again}
        assert len(set(again) & set(first)) >= len(first) - 1
    finally:
        if p.env is not None:
            p.env.close()
        p.store.drop(p.scene)
