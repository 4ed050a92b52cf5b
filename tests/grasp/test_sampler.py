"""Antipodal sampling and eq. (3) on the simulation's object models (no environment needed)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.grasp.gripper import PandaHand
from affordkb.grasp.sampler import sample_antipodal
from affordkb.grasp.scores import stability
from affordkb.kb.params import param
from affordkb.objects import make_object
from affordkb.objects.facts import object_facts, surface_distance
from affordkb.objects.frames import pose_matrix
from affordkb.objects.shapes import yaw_quat

FRICTION = 0.8
# The models' round primitives are 16-gons circumscribing the true shape: up to 2 % of a radius away.
SURFACE_TOL = 1.5e-3
# The bottle of DESIGN.md's physics section: 1 kg, body r 3.5 cm x 20 cm, neck r 1.2 cm x 8 cm.
DESIGN_BOTTLE = {"radius": 0.035, "height": 0.20, "neck_radius": 0.012, "neck_height": 0.08}


def _placed(category: str, seed: int = 1, dims: dict | None = None, yaw: float = 0.4):
    model = make_object(category, seed=seed, dims=dims)
    pose = pose_matrix((0.05, -0.1, 0.8), yaw_quat(yaw))
    return model, pose, ObjectGeometry.from_model(model, pose)


@pytest.fixture(scope="module")
def mug():
    return _placed("Mug")


@pytest.fixture(scope="module")
def bottle():
    return _placed("Bottle")


def _distinct_directions(vectors: np.ndarray, min_angle_deg: float = 20.0) -> int:
    """How many directions are at least ``min_angle_deg`` apart (greedy)."""
    kept: list[np.ndarray] = []
    for v in vectors:
        if all(np.degrees(np.arccos(np.clip(v @ k, -1, 1))) >= min_angle_deg for k in kept):
            kept.append(v)
    return len(kept)


def test_reproducible_with_a_seed(mug):
    _, _, g = mug
    a, b = sample_antipodal(g, seed=3), sample_antipodal(g, seed=3)
    assert len(a) == len(b)
    assert all(np.array_equal(x.pose, y.pose) and x.width == y.width and x.part == y.part for x, y in zip(a, b))
    c = sample_antipodal(g, seed=4)
    assert len(c) != len(a) or not all(np.array_equal(x.pose, y.pose) for x, y in zip(a, c))


@pytest.mark.parametrize("which", ["mug", "bottle"])
def test_hundreds_of_candidates_from_many_directions(which, request):
    model, pose, g = request.getfixturevalue(which)
    cands = sample_antipodal(g, n=300, approaches=6)
    assert len(cands) >= 200
    assert len({c.id for c in cands}) == len(cands)
    assert _distinct_directions(np.array([c.approach for c in cands])) >= 6
    # Each pair comes with `approaches` evenly spread approach directions around its closing axis.
    first = cands[:6]
    assert all(np.allclose(c.contacts, first[0].contacts) for c in first)
    angles = sorted(np.degrees(np.arctan2(c.approach @ first[1].pose[:3, 1], c.approach @ first[1].approach))
                    % 360 for c in first)
    assert np.allclose(np.diff(angles), 60.0, atol=1e-6)


@pytest.mark.parametrize("which", ["mug", "bottle"])
def test_every_candidate_fits_the_hand_and_the_friction_cone(which, request):
    model, pose, g = request.getfixturevalue(which)
    hand = PandaHand.load()
    cone = np.arctan(FRICTION)
    for c in sample_antipodal(g, friction=FRICTION):
        assert c.width <= hand.max_opening and hand.fits(c.width)
        line = (c.contacts[1] - c.contacts[0]) / np.linalg.norm(c.contacts[1] - c.contacts[0])
        assert c.width == pytest.approx(np.linalg.norm(c.contacts[1] - c.contacts[0]))
        # Outward normals: the jaw at contact 0 pushes along +line, the one at contact 1 along -line.
        assert np.arccos(np.clip(-c.normals[0] @ line, -1, 1)) <= cone + 1e-9
        assert np.arccos(np.clip(c.normals[1] @ line, -1, 1)) <= cone + 1e-9
        assert c.normals[0] @ c.normals[1] < 0  # opposed
        assert 0.0 <= c.s_geom <= 1.0
        # The pose: orthonormal, right-handed, closing along the contacts, grip site behind their midpoint.
        r = c.pose[:3, :3]
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-9) and np.linalg.det(r) == pytest.approx(1.0)
        assert abs(c.closing @ line) == pytest.approx(1.0)
        back = c.midpoint - c.position
        assert np.linalg.norm(np.cross(back, c.approach)) < 1e-9
        assert -1e-12 <= back @ c.approach <= hand.max_contact_depth + 1e-12


def test_contacts_lie_on_the_object(bottle):
    model, pose, g = bottle
    cands = sample_antipodal(g)
    pts = np.vstack([c.contacts for c in cands])
    local = (pts - pose[:3, 3]) @ pose[:3, :3]
    assert surface_distance(model, local).max() < SURFACE_TOL


def test_bottle_neck_and_body_both_get_candidates(bottle):
    _, _, g = bottle
    parts = {c.part for c in sample_antipodal(g)}
    assert parts == {"body", "neck"}
    neck = sample_antipodal(g, part="neck")
    assert neck and all(c.part == "neck" for c in neck)
    # A neck grasp spans the neck (about 2.5 cm), not the body under it.
    assert max(c.width for c in neck) < 0.035
    with pytest.raises(KeyError):
        sample_antipodal(g, part="handle")


def test_stability_prefers_a_body_grasp_of_a_1kg_bottle_over_a_neck_grasp():
    model, pose, g = _placed("Bottle", dims=DESIGN_BOTTLE)
    facts = object_facts(model)
    com = pose[:3, :3] @ np.array(facts.com) + pose[:3, 3]
    assert g.com == pytest.approx(com)
    cands = stability(sample_antipodal(g), com, param("lambda_com"))
    body = [c for c in cands if c.part == "body"]
    neck = [c for c in cands if c.part == "neck"]
    assert body and neck
    best = max(cands, key=lambda c: c.s_stable)
    assert best.part == "body"
    assert max(c.s_stable for c in body) > max(c.s_stable for c in neck)
    # Eq. (3) term by term; the mass does not enter it (a 1 kg bottle of any density ranks the same).
    c = neck[0]
    d = np.linalg.norm(c.contacts.mean(axis=0) - com)
    assert c.com_distance == pytest.approx(d)
    assert c.s_stable == pytest.approx(c.s_geom * np.exp(-param("lambda_com") * d * d))
    # lambda_com = 0 turns stability off: s_stable = s_geom.
    assert all(x.s_stable == x.s_geom for x in stability(cands[:5], com, 0.0))


def test_from_points_samples_a_perceived_cloud(mug):
    model, pose, g = mug
    rng = np.random.default_rng(0)
    clouds = {p: trimesh.sample.sample_surface(m, 400, seed=int(rng.integers(1000)))[0] for p, m in g.parts.items()}
    seen = ObjectGeometry.from_points("mug0", clouds, g.com)
    cands = sample_antipodal(seen, part="handle")
    assert cands and all(c.part == "handle" and c.object == "mug0" for c in cands)
