"""Turning an object before the grasp a task needs (affordkb.regrasp): the turns tried, the motion they make and
the geometry they predict from. The whole turn, in a scene, is tests/test_demo_turn.py's."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.regrasp import turned_about, turns


def test_the_turns_tried_are_the_smallest_first_both_ways_up_to_half_a_turn():
    assert np.degrees(turns(45.0)) == pytest.approx([45, -45, 90, -90, 135, -135, 180])
    assert np.degrees(turns(90.0)) == pytest.approx([90, -90, 180])
    assert len(set(np.round(turns(30.0), 9))) == len(turns(30.0))  # half a turn is one turn, not two
    assert np.degrees(turns(50.0)) == pytest.approx([50, -50, 100, -100, 150, -150])  # never past half a turn
    with pytest.raises(ValueError, match="turn_step"):
        turns(0.0)


def test_a_turn_keeps_the_vertical_it_is_about_and_turns_everything_else_about_it():
    t = turned_about(np.array([0.1, -0.2]), np.pi / 2)
    on_axis = np.array([0.1, -0.2, 0.7, 1.0])
    assert t @ on_axis == pytest.approx(on_axis)
    # A point 5 cm along +x of the axis goes 5 cm along +y: counter-clockwise seen from above, at its height.
    assert (t @ [0.15, -0.2, 0.3, 1.0])[:3] == pytest.approx([0.1, -0.15, 0.3])
    assert np.linalg.det(t[:3, :3]) == pytest.approx(1.0) and t[2, :3] == pytest.approx([0, 0, 1])


def test_an_object_moved_keeps_its_parts_shapes_and_carries_its_centre_of_mass():
    handle = trimesh.creation.box((0.02, 0.01, 0.06))
    handle.apply_translation((0.06, 0.0, 0.05))
    body = trimesh.creation.cylinder(radius=0.04, height=0.1)
    body.apply_translation((0.0, 0.0, 0.05))
    mug = ObjectGeometry("mug0", {"body": body, "handle": handle}, np.array([0.01, 0.0, 0.05]),
                         pieces={"body": [body], "handle": [handle]})
    t = turned_about(np.zeros(2), np.pi)
    moved = mug.moved(t)
    assert moved.name == "mug0" and set(moved.parts) == {"body", "handle"}
    assert moved.com == pytest.approx([-0.01, 0.0, 0.05])
    assert moved.parts["handle"].centroid == pytest.approx([-0.06, 0.0, 0.05])  # the handle is on the other side
    for p in mug.parts:
        assert moved.parts[p].volume == pytest.approx(mug.parts[p].volume)
        assert moved.pieces[p][0].vertices == pytest.approx(moved.parts[p].vertices)
    assert mug.parts["handle"].centroid == pytest.approx([0.06, 0.0, 0.05])  # the original stays where it was
