"""Pose estimates in the knowledge base: exact literals, valid triples through a real store, what Prolog reads
back, and refusals that name what is wrong and leave the store (and its mirror) as they were."""

import numpy as np
import pytest
from pyshacl import validate
from rdflib import RDF, Graph, Literal
from scipy.spatial.transform import Rotation

from affordkb import paths
from affordkb.kb.errors import ValidationError
from affordkb.kb.namespace import AKB, scene_graph_iri
from affordkb.kb.store import knowledge_graph
from affordkb.pose.estimate import PoseEstimate
from affordkb.pose.kb import (
    covariance_literal,
    estimate_node,
    estimate_triples,
    pose_literal,
    read_covariance,
    read_pose,
)

MUG = [(AKB.mug0, RDF.type, AKB.Mug)]
AXES = ("rx", "ry", "rz", "tx", "ty", "tz")


def covariance(seed: int = 0) -> np.ndarray:
    """A symmetric positive definite 6x6 with floats that have no short decimal form (1/3 ...)."""
    A = np.random.default_rng(seed).normal(size=(6, 6)) / 3.0
    C = A @ A.T * 1e-3 + np.diag([1 / 3, 1e-7, 2e-17, 1e-5, 7e-6, 0.1])
    return (C + C.T) / 2


def rigid(seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.normal(size=3) / 3.0
    return T


def estimate(time: float = 1.25, seed: int = 0, source: str = "icp", fitness: float | None = 0.875) -> PoseEstimate:
    return PoseEstimate("mug0", rigid(seed), covariance(seed), fitness, 0.0021, time, source)


# ---------------------------------------------------------------- literals
@pytest.mark.parametrize("seed", range(5))
def test_covariance_round_trips_exactly(seed):
    C = covariance(seed)
    lit = covariance_literal(C)
    assert lit.datatype == AKB.Covariance6 and len(str(lit).split(" ")) == 36
    back = read_covariance(lit)
    assert back.shape == (6, 6) and np.array_equal(back, C)  # every bit: repr of each float
    assert covariance_literal(back) == lit
    assert read_covariance(str(lit)).tobytes() == C.tobytes()


@pytest.mark.parametrize("seed", range(5))
def test_pose_round_trips(seed):
    T = rigid(seed)
    lit = pose_literal(T)
    words = str(lit).split(" ")
    assert lit.datatype == AKB.Pose and len(words) == 7
    assert float(words[3]) >= 0  # qw, canonical sign
    back = read_pose(lit)
    assert np.array_equal(back[:3, 3], T[:3, 3]) and np.array_equal(back[3], [0, 0, 0, 1])
    assert np.abs(back[:3, :3] - T[:3, :3]).max() < 1e-15  # a quaternion in between: rounding only
    again = [float(w) for w in str(pose_literal(back)).split(" ")]
    assert again[:3] == [float(w) for w in words[:3]]
    assert np.abs(np.array(again[3:]) - [float(w) for w in words[3:]]).max() < 1e-15


def test_pose_literal_has_the_documented_form():
    T = np.eye(4)
    T[:3, 3] = [0.1, -0.2, 0.8]
    T[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    x, y, z, qw, qx, qy, qz = map(float, str(pose_literal(T)).split(" "))
    assert (x, y, z) == (0.1, -0.2, 0.8)
    assert np.allclose([qw, qx, qy, qz], [np.sqrt(0.5), 0, 0, np.sqrt(0.5)])
    assert np.array_equal(read_pose("0.1 -0.2 0.8 1 0 0 0"), np.array(
        [[1, 0, 0, 0.1], [0, 1, 0, -0.2], [0, 0, 1, 0.8], [0, 0, 0, 1]]))


@pytest.mark.parametrize(("read", "text", "why"), [
    (read_covariance, " ".join(["0.0"] * 35), "has 35"),
    (read_covariance, " ".join(["0.0"] * 35 + ["nan"]), "not finite"),
    (read_covariance, " ".join(["0.0"] * 35 + ["x"]), "not a number"),
    (read_pose, "0 0 0 1 0 0", "has 6"),
    (read_pose, "0 0 0 2 0 0 0", "norm is 2"),
    (read_pose, "0 0 inf 1 0 0 0", "not finite"),
])
def test_readers_refuse_malformed_literals(read, text, why):
    with pytest.raises(ValueError, match=why):
        read(text)


def test_readers_refuse_other_datatypes():
    with pytest.raises(ValueError, match="akb:Pose"):
        read_pose(Literal("0 0 0", datatype=AKB.Vector3))
    with pytest.raises(ValueError, match="akb:Covariance6"):
        read_covariance(pose_literal(np.eye(4)))


def test_writers_refuse_wrong_shapes():
    with pytest.raises(ValueError, match="6x6"):
        covariance_literal(np.eye(5))
    with pytest.raises(ValueError, match="rigid"):
        pose_literal(np.diag([2.0, 1, 1, 1]))
    with pytest.raises(ValueError, match="4x4"):
        pose_literal(np.eye(3))


# ---------------------------------------------------------------- triples
def test_estimate_triples_name_one_node_per_object():
    triples = estimate_triples(estimate())
    node = AKB.pose_mug0
    assert estimate_node("mug0") == node and {s for s, _p, _o in triples} == {node}
    props = {p: o for _s, p, o in triples}
    assert props[RDF.type] == AKB.PoseEstimate and props[AKB.estimateOf] == AKB.mug0
    assert props[AKB.time] == Literal(1.25) and str(props[AKB.poseSource]) == "icp"
    assert props[AKB.fitness] == Literal(0.875)
    assert {s for s, _p, _o in estimate_triples(estimate(), node_name="mug0_by_icp")} == {AKB.mug0_by_icp}
    assert AKB.fitness not in {p for _s, p, _o in estimate_triples(estimate(fitness=None))}


def test_estimate_in_store_reads_back_from_prolog(store, engine, scene_id):
    est = estimate()
    store.add(scene_id, MUG + estimate_triples(est))
    graph = str(scene_graph_iri(scene_id))
    assert store.mirror.triples(graph) == store.triples(scene_id)  # the new datatype is mirrored exactly
    rows = engine.query("triple(E, akb:estimateOf, O), triple(E, akb:pose, P), triple(E, akb:poseCovariance, C), "
                        "triple(E, akb:time, T), triple(E, akb:poseSource, S), triple(E, akb:fitness, F)",
                        scene=scene_id).rows
    assert len(rows) == 1
    row = rows[0]
    assert row["E"] == AKB.pose_mug0 and row["O"] == AKB.mug0
    assert np.array_equal(read_covariance(row["C"]), est.covariance)
    assert np.array_equal(read_pose(row["P"])[:3, 3], est.pose[:3, 3])
    assert row["T"] == 1.25 and row["F"] == 0.875 and str(row["S"]) == "icp"
    assert [r["E"] for r in engine.query("instance_of(E, akb:'PoseEstimate')", scene=scene_id)] == [AKB.pose_mug0]


def test_newer_estimate_replaces_the_older_in_a_diff(store, engine, scene_id):
    """What the scene writer does: diff the new triples against the store's; the same node takes the new values."""
    store.add(scene_id, MUG + estimate_triples(estimate(time=1.0, seed=1)))
    newer = set(MUG + estimate_triples(estimate(time=2.0, seed=2, source="tracker")))
    current = store.triples(scene_id)
    with store.transaction(scene_id) as tx:
        tx.remove_all(current - newer)
        tx.add_all(sorted(newer - current))
    assert store.triples(scene_id) == newer
    rows = engine.query("triple(E, akb:estimateOf, akb:mug0), triple(E, akb:time, T), triple(E, akb:poseSource, S)",
                        scene=scene_id).rows
    assert [(r["E"], r["T"], str(r["S"])) for r in rows] == [(AKB.pose_mug0, 2.0, "tracker")]


def test_shapes_agree_with_pyshacl_on_an_estimate():
    shapes = Graph().parse(paths.shapes_file(), format="turtle")
    kb = knowledge_graph()
    good = Graph()
    for t in MUG + estimate_triples(estimate()):
        good.add(t)
    conforms, _g, text = validate(good + kb, shacl_graph=shapes, inference="none", advanced=False)
    assert conforms, text
    bad = Graph()
    for t in MUG + [t for t in estimate_triples(estimate()) if t[1] != AKB.poseSource]:
        bad.add(t)
    conforms, _g, _text = validate(bad + kb, shacl_graph=shapes, inference="none", advanced=False)
    assert not conforms


# ---------------------------------------------------------------- refusals
def _with_covariance(text: str) -> Literal:
    return Literal(text, datatype=AKB.Covariance6)


def _asymmetric() -> np.ndarray:
    C = covariance()
    C[1, 4] += 1e-4
    return C


def _negative_variance() -> np.ndarray:
    C = covariance()
    C[3, 3] = -1e-6
    return C


def _nan() -> np.ndarray:
    C = covariance()
    C[2, 5] = C[5, 2] = np.nan
    return C


BAD_COVARIANCES = {
    "35_numbers": (lambda: _with_covariance(" ".join(str(covariance_literal(covariance())).split(" ")[:35])),
                   "has 35 space-separated numbers, needs 36"),
    "nan": (lambda: covariance_literal(_nan()), "entry 18 [rz, tz] is 'nan', not a finite number"),
    "too_large": (lambda: _with_covariance(" ".join(["1e400"] + ["0.0"] * 35)), "'1e400', not a finite number"),
    "not_a_number": (lambda: _with_covariance(" ".join(["0.0"] * 35 + ["big"])), "'big', not a decimal number"),
    "two_spaces": (lambda: _with_covariance(" ".join(["0.0"] * 35) + "  0.0"), "has 37"),
    "asymmetric": (lambda: covariance_literal(_asymmetric()), "not symmetric: [ry, ty] is"),
    "negative_variance": (lambda: covariance_literal(_negative_variance()),
                          "the variance [tx, tx] is -1e-06, negative"),
}


@pytest.mark.parametrize("case", sorted(BAD_COVARIANCES))
def test_bad_covariance_is_refused_and_store_unchanged(store, scene_id, case):
    make, why = BAD_COVARIANCES[case]
    store.add(scene_id, MUG + estimate_triples(estimate()))
    graph = str(scene_graph_iri(scene_id))
    before, mirrored = store.triples(scene_id), store.mirror.triples(graph)
    old = next(o for _s, p, o in before if p == AKB.poseCovariance)
    with pytest.raises(ValidationError) as err, store.transaction(scene_id) as tx:
        tx.remove((AKB.pose_mug0, AKB.poseCovariance, old))
        tx.add((AKB.pose_mug0, AKB.poseCovariance, make()))
    text = str(err.value)
    assert "akb:pose_mug0 akb:poseCovariance" in text and "is not a well-formed akb:Covariance6" in text
    assert why in text, text
    assert store.triples(scene_id) == before and store.mirror.triples(graph) == mirrored


def test_bad_covariance_in_a_new_estimate_writes_nothing(store, scene_id):
    triples = [(s, p, covariance_literal(_asymmetric()) if p == AKB.poseCovariance else o)
               for s, p, o in estimate_triples(estimate())]
    with pytest.raises(ValidationError, match="not symmetric"):
        store.add(scene_id, MUG + triples)
    assert store.triples(scene_id) == set()


def test_symmetry_within_tolerance_is_accepted(store, scene_id):
    C = covariance()
    C[0, 3] *= 1 + 1e-13  # rounding from (C + C.T) / 2 of a computed covariance, far below the tolerance
    triples = [(s, p, covariance_literal(C) if p == AKB.poseCovariance else o)
               for s, p, o in estimate_triples(estimate())]
    store.add(scene_id, MUG + triples)


def _without(p):
    return lambda ts: [t for t in ts if t[1] != p]


def _with(p, o):
    return lambda ts: [t if t[1] != p else (t[0], p, o) for t in ts]


INCOMPLETE = {
    "no_source": (_without(AKB.poseSource), "akb:poseSource: needs at least 1"),
    "no_pose": (_without(AKB.pose), "akb:pose: needs at least 1"),
    "no_time": (_without(AKB.time), "akb:time: needs at least 1"),
    "no_covariance": (_without(AKB.poseCovariance), "akb:poseCovariance: needs at least 1"),
    "untyped": (_without(RDF.type), "must be typed akb:PoseEstimate"),
    "two_objects": (lambda ts: [*ts, (AKB.pose_mug0, AKB.estimateOf, AKB.mug1)], "akb:estimateOf: allows at most 1"),
    "fitness_above_1": (_with(AKB.fitness, Literal(1.5)), "must be <= 1"),
    "source_not_string": (_with(AKB.poseSource, Literal(3)), "is not a well-formed xsd:string"),
    "of_no_object": (_with(AKB.estimateOf, AKB.Graspable), "is not an instance of akb:PhysicalObject"),
    "pose_too_short": (_with(AKB.pose, Literal("0 0 0", datatype=AKB.Pose)), "is not a well-formed akb:Pose"),
}


@pytest.mark.parametrize("case", sorted(INCOMPLETE))
def test_incomplete_estimates_are_refused(store, scene_id, case):
    change, why = INCOMPLETE[case]
    with pytest.raises(ValidationError, match=why):
        store.add(scene_id, MUG + [(AKB.mug1, RDF.type, AKB.Mug)] + change(estimate_triples(estimate())))
    assert store.triples(scene_id) == set()


# ---------------------------------------------------------------- reference meshes
def test_reference_mesh_is_vocabulary_and_read_relative_to_its_file(store, scene_id, tmp_path):
    store.add(scene_id, MUG + [(AKB.mug0, AKB.referenceMesh, Literal("meshes/mug.ply"))])
    with pytest.raises(ValidationError, match="akb:referenceMesh"):
        store.add(scene_id, [(AKB.Mug, AKB.referenceMesh, Literal(1.0))])
    from affordkb.pose.reference import MeshRegistry

    f = tmp_path / "meshes.ttl"
    f.write_text('@prefix akb: <https://w3id.org/affordkb#> .\nakb:Bottle akb:referenceMesh "m/bottle.ply" .\n')
    registry = MeshRegistry(knowledge_graph(), [f])
    assert registry.mesh_for("bottle0", AKB.WineBottle) == (tmp_path / "m" / "bottle.ply").resolve()
