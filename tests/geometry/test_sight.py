"""What a camera sees past convex bodies (geometry.sight)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from affordkb.geometry.sight import share_in_sight

BOX = trimesh.creation.box((0.1, 0.1, 0.1)).vertices  # a 10 cm cube about the origin
EYE = np.array([1.0, 0.0, 0.0])  # looking along -x
MARGIN = 0.003


def test_a_point_behind_a_box_is_hidden_and_one_in_front_or_beside_it_is_seen():
    behind, front, beside = [-0.1, 0.0, 0.0], [0.1, 0.0, 0.0], [-0.1, 0.2, 0.0]
    assert share_in_sight(np.array([behind]), EYE, [BOX], MARGIN) == 0.0
    assert share_in_sight(np.array([front, beside]), EYE, [BOX], MARGIN) == 1.0
    assert share_in_sight(np.array([behind, front]), EYE, [BOX], MARGIN) == pytest.approx(0.5)


def test_a_point_on_the_boxs_own_face_towards_the_eye_is_seen_and_on_its_far_face_not():
    assert share_in_sight(np.array([[0.05, 0.0, 0.0]]), EYE, [BOX], MARGIN) == 1.0
    assert share_in_sight(np.array([[-0.05, 0.0, 0.0]]), EYE, [BOX], MARGIN) == 0.0


def test_nothing_in_the_way_sees_everything_and_nothing_to_see_is_all_seen():
    pts = np.random.default_rng(0).normal(size=(20, 3))
    assert share_in_sight(pts, EYE * 10, [], MARGIN) == 1.0
    assert share_in_sight(np.zeros((0, 3)), EYE, [BOX], MARGIN) == 1.0


def test_a_wall_thinner_than_a_millimetre_hides_what_is_behind_it_wherever_it_stands():
    wall = trimesh.creation.box((0.0005, 0.2, 0.2)).vertices
    for x in np.linspace(-0.9, 0.9, 37):  # the wall anywhere between the point (at x = -1) and the eye
        assert share_in_sight(np.array([[-1.0, 0.0, 0.0]]), EYE, [wall + [x, 0.0, 0.0]], MARGIN) == 0.0
    assert share_in_sight(np.array([[-1.0, 0.3, 0.0]]), EYE, [wall], MARGIN) == 1.0  # beside it
