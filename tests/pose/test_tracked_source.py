"""TrackedPoses (pose/source.py) when the detector misses an object: it looks again before it says it has no pose.

Frames are rendered with the repository's z-buffer (pose/render.py): a box standing on a table. The `look` the
source is given drops the box's detection in its first frames, as the sim detector's noise sometimes does.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scenery import look_at, table

from affordkb.perception.detectors.base import Detection
from affordkb.perception.frame import RGBDFrame
from affordkb.pose.params import pose_params
from affordkb.pose.reference import from_mesh
from affordkb.pose.render import render_depth
from affordkb.pose.source import TrackedPoses

SIZE = 200
K = np.array([[200.0, 0.0, SIZE / 2], [0.0, 200.0, SIZE / 2], [0.0, 0.0, 1.0]])
CAMERA = look_at((0.6, 0.0, 0.4), (0.0, 0.0, 0.05))
TRUTH = np.eye(4)
TRUTH[:3, 3] = (0.0, 0.0, 0.05)


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    mesh = trimesh.creation.box(extents=(0.06, 0.04, 0.1))
    path = tmp_path_factory.mktemp("meshes") / "box.ply"
    mesh.export(path)
    d = render_depth(mesh.vertices, mesh.faces, TRUTH, K, CAMERA, (SIZE, SIZE))
    t = table()
    under = render_depth(t.vertices, t.faces, np.eye(4), K, CAMERA, (SIZE, SIZE))
    mask = (d > 0) & ((under == 0) | (d <= under))
    depth = np.where(mask, d, under)
    return from_mesh(path), depth, mask


def source(box, missed: int):
    """A tracker of box0 whose first `missed` frames do not detect it; returns (source, calls)."""
    reference, depth, mask = box
    calls = []

    def look(t: float):
        calls.append(t)
        frame = RGBDFrame(depth=depth.copy(), intrinsics=K, extrinsics=CAMERA, time=t)
        seen = len(calls) > missed
        ys, xs = np.nonzero(mask)
        det = Detection("box", mask, 0.9, "box0", (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())))
        return frame, [det] if seen else []

    return TrackedPoses.start({"box0": reference}, look, lambda: 0.0), calls


def test_an_object_missed_in_the_first_frame_is_looked_for_again_and_found(box):
    src, calls = source(box, missed=2)
    assert src.names == []  # the first frame did not show it
    pose = src.pose("box0")
    assert np.linalg.norm(pose[:3, 3] - TRUTH[:3, 3]) < 0.01
    assert len(calls) == 3  # the first frame, and two more looks at the same instant


def test_an_object_no_frame_shows_has_no_pose_and_the_error_names_it(box):
    src, calls = source(box, missed=100)
    with pytest.raises(KeyError, match="no pose of 'box0'"):
        src.pose("box0")
    assert len(calls) == 1 + pose_params().source.look_again
    with pytest.raises(KeyError, match="no pose of 'box0'"):
        src.pose("box0")  # asked again at the same instant: it was looked for already
    with pytest.raises(KeyError, match="no pose of 'cup9'"):
        src.pose("cup9")  # not tracked at all: no frame is taken for it
    assert len(calls) == 1 + pose_params().source.look_again


def test_a_detection_that_names_no_object_is_the_track_of_its_label_where_the_track_says_it_is(box):
    """A perceived run's detector names nothing: the box's detection is found among look-alikes by its label and
    by where its points were last seen, whatever order the detector lists them in."""
    reference, depth, mask = box
    ys, xs = np.nonzero(mask)
    bbox = (int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max()))
    # A look-alike: a box-labelled detection on bare table far to the side, and a can on the box's own pixels.
    elsewhere = np.zeros_like(mask)
    elsewhere[SIZE - 30:SIZE - 5, 5:30] = True
    frames = []

    def look(t: float):
        frame = RGBDFrame(depth=depth.copy(), intrinsics=K, extrinsics=CAMERA, time=t)
        frames.append(t)
        dets = [Detection("box", elsewhere, 0.9), Detection("can", mask, 0.9, box=bbox), Detection("box", mask, 0.9)]
        return frame, dets[::-1] if len(frames) % 2 else dets

    first_frame = RGBDFrame(depth=depth.copy(), intrinsics=K, extrinsics=CAMERA, time=0.0)
    clock = [0.0]
    src = TrackedPoses.start({"box0": reference}, look, lambda: clock[0],
                             first=(first_frame, [Detection("box", mask, 0.9, "box0", bbox)]), labels={"box0": "box"})
    for k in range(1, 5):
        clock[0] = 0.1 * k
        pose = src.pose("box0")
        assert np.linalg.norm(pose[:3, 3] - TRUTH[:3, 3]) < 0.01
    assert len(frames) == 4 and "not detected" not in src.statuses["box0"]
