"""`affordkb plan --frame FILE.npz`: a grasp plan from one saved RGB-D frame, with no server and no simulator."""

from __future__ import annotations

import json

import pytest

from affordkb.cli import main

SIZE = 384  # at 256 pixels the mug's handle is too small in the exact segmentation for a handle grasp


@pytest.fixture(scope="module")
def frame_file(tmp_path_factory):
    """A frame of the built-in clutter scene, saved as a camera would write it."""
    pytest.importorskip("robosuite")
    pytest.importorskip("fcl")
    from affordkb.pipeline import Pipeline

    path = tmp_path_factory.mktemp("frame") / "clutter.npz"
    p = Pipeline("clutter", encoder="lexical", perception="perceived", size=SIZE)
    try:
        p.reset()
        p.perceive()
        p.frame.save(path)
    finally:
        p.env.close()
    return path


@pytest.mark.slow
def test_plan_from_a_frame_prints_the_plan_as_json(frame_file, capsys):
    rc = main(["plan", "--frame", str(frame_file), "--task", "pick_and_place", "--object", "mug0", "--json",
               "--encoder", "lexical"])
    out = capsys.readouterr().out
    plan = json.loads(out[out.index("{"):])
    assert rc == 0, out
    assert plan["object"] == "mug0"
    assert plan["ranked"] and plan["ranked"][0]["part"] in ("handle", "body")


@pytest.mark.slow
def test_plan_from_a_frame_names_an_object_it_does_not_show(frame_file, capsys):
    rc = main(["plan", "--frame", str(frame_file), "--task", "pouring", "--object", "cup9", "--encoder", "lexical"])
    err = capsys.readouterr().err
    assert rc == 2 and "cup9" in err and "mug0" in err


def test_a_missing_frame_file_exits_2_naming_it(tmp_path, capsys):
    missing = tmp_path / "nowhere.npz"
    assert main(["plan", "--frame", str(missing), "--task", "pouring", "--object", "mug0"]) == 2
    err = capsys.readouterr().err
    assert str(missing) in err and "no such file" in err


def test_a_file_that_is_not_a_frame_exits_2_naming_it(tmp_path, capsys):
    bad = tmp_path / "notes.npz"
    bad.write_bytes(b"not a zip file")
    assert main(["plan", "--frame", str(bad), "--task", "pouring", "--object", "mug0"]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err and "not a frame" in err


def test_a_frame_has_no_oracle(tmp_path, capsys):
    f = tmp_path / "f.npz"
    f.write_bytes(b"")
    assert main(["plan", "--frame", str(f), "--task", "pouring", "--object", "mug0", "--perception", "oracle"]) == 2
    assert "oracle" in capsys.readouterr().err
