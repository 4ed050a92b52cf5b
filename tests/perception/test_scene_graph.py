"""Frames from the real simulator to scene graphs in the store and in Prolog."""

import numpy as np
import pytest
from pyshacl import validate
from rdflib import Graph

from affordkb import paths
from affordkb.kb.namespace import AKB
from affordkb.perception.detectors.base import Detection
from affordkb.perception.frame import FrameError, NotPerceived, RGBDFrame
from affordkb.perception.scene_graph import SceneWriter

pytestmark = pytest.mark.slow


def rels(graph):
    return {(s, str(p).split("#")[1], o) for s, p, o in graph.relations if o != "robot0"}


@pytest.fixture(scope="module")
def mug_on_plate(scenes):
    return scenes.render(scenes.stacked("Plate", "Mug", "on"))


def test_mug_on_plate(builder, mug_on_plate, store, engine, scene_id):
    _env, frame = mug_on_plate
    g = builder.build(frame)
    assert {("mug0", "on", "plate0"), ("plate0", "supporting", "mug0")} <= rels(g)
    assert not {r for r in rels(g) if r[1] in ("in", "inside")}
    SceneWriter(store, scene_id).write(g)
    assert engine.query("triple(akb:mug0, akb:on, akb:plate0)", scene=scene_id)
    assert engine.query("grasp_part(pouring, mug0, P)", scene=scene_id).rows == [{"P": AKB.mug0_handle}]


def test_bowl_in_basket(builder, scenes):
    _env, frame = scenes.render(scenes.stacked("Basket", "Bowl", "in"))
    r = rels(builder.build(frame))
    assert {("bowl0", "in", "basket0"), ("bowl0", "inside", "basket0")} <= r
    assert ("bowl0", "on", "basket0") not in r  # nothing is both on and in the same thing


def test_written_graph_is_valid_for_pyshacl(builder, mug_on_plate, kb):
    g = builder.build(mug_on_plate[1], target="mug0")
    data = Graph()
    for t in g.triples():
        data.add(t)
    shapes = Graph().parse(paths.shapes_file())
    conforms, _r, text = validate(data + kb, shacl_graph=shapes, inference="none")
    assert conforms, text


def test_centre_of_mass_and_parts(builder, mug_on_plate):
    g = builder.build(mug_on_plate[1])
    mug = next(o for o in g.objects if o.name == "mug0")
    assert {p.cls for p in mug.parts} == {AKB.Handle, AKB.Body}
    assert mug.mass is not None and mug.mass > 0
    assert np.all(mug.centre_of_mass >= mug.lo - 1e-6) and np.all(mug.centre_of_mass <= mug.hi + 1e-6)


class EmptyMaskDetector:
    """A detector that reports an object whose mask has no pixels (as a broken backend might)."""

    name = "empty"

    def detect(self, frame, prompts=None):
        return [Detection(label="mug", mask=np.zeros(frame.shape, bool), name="mug9")]


@pytest.mark.parametrize("case", ["depth_shape", "nan_depth", "rgb_shape", "bad_intrinsics", "empty_mask"])
def test_bad_frame_writes_nothing(builder, mug_on_plate, store, scene_id, kb, case):
    from affordkb.perception.scene_graph import SceneGraphBuilder

    frame = mug_on_plate[1]
    writer = SceneWriter(store, scene_id)
    writer.write(builder.build(frame))
    before = store.triples(scene_id)
    b = builder
    if case == "depth_shape":
        bad = RGBDFrame(**{**frame.__dict__, "depth": frame.depth[:-1]})
    elif case == "nan_depth":
        d = frame.depth.copy()
        d[10, 10] = np.nan
        bad = RGBDFrame(**{**frame.__dict__, "depth": d})
    elif case == "rgb_shape":
        bad = RGBDFrame(**{**frame.__dict__, "rgb": frame.rgb[:, :-2]})
    elif case == "bad_intrinsics":
        bad = RGBDFrame(**{**frame.__dict__, "intrinsics": np.zeros((3, 3))})
    else:
        bad, b = frame, SceneGraphBuilder(kb, detector=EmptyMaskDetector(), encoder="lexical")
    with pytest.raises(FrameError) as e:
        writer.write(b.build(bad))
    assert {"depth_shape": "shape", "nan_depth": "NaN", "rgb_shape": "rgb", "bad_intrinsics": "intrinsics",
            "empty_mask": "mask of mug9 is empty"}[case] in str(e.value)
    assert store.triples(scene_id) == before


def test_an_object_not_in_the_frame_is_its_own_error(builder, mug_on_plate):
    """The task runner looks from another camera on this error, and only on it (it tells it by its type)."""
    for kwargs in ({"target": "cup7"}, {"held": "cup7"}):
        with pytest.raises(NotPerceived, match=r"'cup7' is not among the perceived objects: \['mug0', 'plate0'\]") as e:
            builder.build(mug_on_plate[1], **kwargs)
        assert isinstance(e.value, FrameError) and (e.value.name, e.value.perceived) == ("cup7", ["mug0", "plate0"])


def test_only_what_changed_is_written(builder, store, engine, scene_id, scenes):
    from affordkb.perception.sources import frame_from_sim
    from affordkb.sim.camera import Cameras
    from affordkb.sim.scene import clutter_scene

    env, f1 = scenes.render(clutter_scene("Mug", seed=3), time=1.0)
    writer = SceneWriter(store, scene_id)
    g1 = builder.build(f1, target="mug0")
    added, removed = writer.write(g1)
    assert added == len(store.triples(scene_id)) and removed == 0
    # The same view a moment later: nothing moved, nothing is written.
    g1b = builder.build(RGBDFrame(**{**f1.__dict__, "time": 1.5}), target="mug0")
    assert writer.write(g1b) == (0, 0)
    # Move one neighbour 4 cm: only its facts, its relations and its risk edge change.
    other = next(o.name for o in g1.objects if o.name != "mug0")
    pos, quat = env.object_pose(other)
    env.sim.data.set_joint_qpos(env.objects[other].free_joint, np.concatenate([pos + [0.0, 0.04, 0.0], quat]))
    env.sim.forward()
    env.settle(10)
    f2 = frame_from_sim(Cameras(env).render("agentview"), time=2.0)
    added, removed = writer.write(builder.build(f2, target="mug0"))
    assert 0 < added < len(store.triples(scene_id)) / 3
    row = engine.query(f"triple(akb:{other}, akb:position, P)", scene=scene_id).rows
    assert len(row) == 1


def test_clutter_report(builder, scenes):
    from affordkb.sim.scene import clutter_scene

    layout = clutter_scene("Mug", seed=5)
    _env, frame = scenes.render(layout)
    g = builder.build(frame, target="mug0")
    assert len(g.objects) >= 6 and g.triplets() >= 30
    assert g.risks and all(e.source == "mug0" for e in g.risks)
