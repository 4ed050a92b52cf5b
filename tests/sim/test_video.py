"""Rollout videos (sim/video.py): real renderer, real ffmpeg, read back with imageio.

A recorded pick writes an MP4 of the stated size and rate whose frames change as the arm moves; recording changes
nothing the robot does (the same joint states, the perception camera's noise stream untouched); a task run with
--video-all keeps the trial's video under its name; and without a video nothing is recorded or rendered.
"""

from __future__ import annotations

import os
import subprocess
import sys
import types

import numpy as np
import pytest

from affordkb.tasks.runner import Trial, Videos


def frames_of(path) -> list[np.ndarray]:
    import imageio.v2 as imageio

    # Iterate: the ffmpeg reader's length is inf, so list(reader) would try to allocate it.
    return [f for f in imageio.get_reader(str(path), format="FFMPEG")]


@pytest.mark.slow
def test_the_demo_records_its_pick_into_an_mp4_of_the_stated_size(tmp_path, capsys):
    """`affordkb demo --video`: a short perceived pick (the guard refuses any oracle read the recorder might make)."""
    from affordkb.demo import run_demo
    from affordkb.sim.video import video_params

    video = tmp_path / "pick.mp4"
    assert run_demo("pour with the mug", scene="mug", encoder="lexical", out_dir=tmp_path / "runs", video=video) == 0
    out = capsys.readouterr().out
    p = video_params()
    frames = frames_of(video)
    assert f"video {video}: {len(frames)} frames at {20 / p.every:g} per second, {p.width}x{p.height}" in out, out
    assert len(frames) > 20  # a pick is some 100 control steps: one frame in every 4, the first and the held last
    assert all(f.shape == (p.height, p.width, 3) for f in frames)
    # The arm moves: frames differ over time (more than the codec's noise), and the last holds the outcome.
    change = [float(np.abs(frames[0].astype(int) - f.astype(int)).mean()) for f in frames[1:]]
    assert max(change) > 5.0, change
    assert np.array_equal(frames[-1], frames[-2]) or np.abs(frames[-1].astype(int) - frames[-2]).mean() < 1.0


@pytest.mark.slow
def test_recording_changes_nothing_the_robot_does(tmp_path):
    """The same motions with and without a recorder end in the same joint state, and the perception camera's
    seeded depth-noise stream is not drawn from by the video's frames."""
    from affordkb.sim.builtin import builtin_scene
    from affordkb.sim.camera import Cameras
    from affordkb.sim.depth_noise import DepthNoise
    from affordkb.sim.env import make_env
    from affordkb.sim.skills import Skills, top_down
    from affordkb.sim.video import Recorder

    layout, _target = builtin_scene("mug", 0)
    env = make_env(layout)
    try:
        perception = Cameras(env, 64, 64, depth_noise=DepthNoise.from_settings(), seed=7)

        def motions() -> np.ndarray:
            env.reset()
            env.settle()
            sk = Skills(env)
            start = sk.current_pose().pos
            for d in ((0.08, 0.0, -0.08), (0.0, 0.08, 0.0)):
                assert sk.move_to(top_down(start + np.array(d))).steps > 0
            return env.sim.data.qpos.copy()

        plain = motions()
        assert getattr(env, "step_hook", None) is None
        noise = perception.rng.bit_generator.state
        rec = Recorder(env, tmp_path / "moves.mp4")
        recorded = motions()
        rec.close("done")
        assert getattr(env, "step_hook", None) is None  # closing the recorder removes its hook
        assert np.array_equal(plain, recorded)
        assert perception.rng.bit_generator.state == noise
        assert rec.frames > 5 and len(frames_of(tmp_path / "moves.mp4")) == rec.frames
    finally:
        env.close()


@pytest.mark.slow
def test_a_run_with_video_all_keeps_the_trial_video_under_its_name(tmp_path):
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"), HF_HUB_OFFLINE="1")
    videos = tmp_path / "videos"
    r = subprocess.run([sys.executable, "-m", "affordkb.cli", "run", "place_in_container", "--trials", "1",
                        "--method", "geometry", "--perception", "oracle", "--workers", "1", "--quiet",
                        "--out", str(tmp_path / "out"), "--video", str(videos), "--video-all"],
                       env=env, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    assert sorted(f.name for f in videos.iterdir()) == ["place_in_container-geometry-0.mp4"]  # no recording left
    frames = frames_of(videos / "place_in_container-geometry-0.mp4")
    assert len(frames) > 20 and frames[0].shape[2] == 3


def test_videos_are_named_by_task_method_trial_and_kept_when_the_trial_failed(tmp_path):
    trial = Trial("place_in_container", "full", 3, seed=11, perception="oracle")
    assert Videos(str(tmp_path)).name(trial) == "place_in_container-full-3"
    both = Videos(str(tmp_path), name_mode=True)
    assert both.name(trial) == "place_in_container-full-3-oracle"
    for videos, failed, kept in ((Videos(str(tmp_path)), False, None), (Videos(str(tmp_path)), True, True),
                                 (Videos(str(tmp_path), every_trial=True), False, True)):
        videos.recording(trial).write_bytes(b"mp4")
        got = videos.finish(trial, failed)
        assert (got is not None) == bool(kept)
        assert not videos.recording(trial).exists()
        if got is not None:
            assert got.name == "place_in_container-full-3.mp4"
            got.unlink()
    assert videos.finish(trial, True) is None  # nothing recorded (the trial broke before its scene was made)


def test_without_a_video_nothing_is_recorded_or_rendered():
    """No --video: the recording block makes no recorder, no environment and no renderer, and leaves the pipeline's
    monitors and plans as they are; the commands' defaults ask for none."""
    from affordkb.cli import build_parser
    from affordkb.demo import recording

    pipe = types.SimpleNamespace(env=None, camera="agentview", watchers=[],
                                 reset=lambda: pytest.fail("a pipeline without a video must not be made to reset"))
    with recording(pipe, None) as rec:
        assert rec is None
    assert pipe.env is None and pipe.watchers == []
    parser = build_parser()
    assert parser.parse_args(["demo"]).video is None
    args = parser.parse_args(["run", "suite"])
    assert args.video is None and not args.video_all
    with pytest.raises(SystemExit):
        parser.parse_args(["demo", "--video", "pick.avi"])  # an .mp4 is asked for


def test_video_all_without_a_folder_is_a_user_error(cli_env):
    r = subprocess.run([sys.executable, "-m", "affordkb.cli", "run", "place_in_container", "--video-all"],
                       env=cli_env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--video-all" in r.stderr and "--video DIR" in r.stderr, r.stderr
