"""Rollout videos: an MP4 of the control steps from a scene camera, with the plan and the monitor burned in.

A :class:`Recorder` is the environment's step hook (:func:`affordkb.sim.skills.set_step_hook`): after every
control step of any Skills on the environment it is told the skill running and the grasp the pick goes for, and
every ``every``-th step (``video.json``) it renders a frame from its own noiseless camera (its own
:class:`~affordkb.sim.camera.Cameras`: the perception cameras' depth-noise streams are never drawn from) and
writes it with imageio's ffmpeg. Over the picture go text lines (the time and the phase; the grasp's part and
score; the largest risk the monitor sees; a trigger's reason when it fires) and, until the fingers have closed,
the planned grasp's gripper projected into the image.

What the overlay says comes from what the caller gives it: the plans (:meth:`Recorder.planned`) and the
execution monitors (:meth:`Recorder.watch`, duck-typed: ``triggers`` with a ``reason``, ``last_edges`` with
``target`` and ``risk``, ``threshold``). It reads the robot's own state and renders frames, nothing else: in a
perceived run it is no decision-path read (:mod:`affordkb.sim.oracle`), and it acts on nothing, so a trial
recorded does what it does unrecorded.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from affordkb.params_file import load

PARAMS_FILE = Path(__file__).with_name("video.json")

WHITE, YELLOW, RED, GREEN, CYAN = (255, 255, 255), (255, 220, 60), (255, 70, 60), (60, 230, 90), (90, 220, 255)


@dataclass(frozen=True)
class VideoParams:
    """Everything in sim/video.json; its "_why" entries say what each is for."""

    every: int
    width: int
    height: int
    fast: bool
    codec: str
    quality: int
    hold_seconds: float
    trigger_seconds: float
    match_tolerance: float
    font_scale: float
    line_height: int
    finger_length: float
    open_half_width: float
    marker_phases: tuple[str, ...]


@lru_cache(maxsize=1)
def video_params() -> VideoParams:
    """The packaged video parameters, read once."""
    return load(VideoParams, PARAMS_FILE)


def require_writer() -> None:
    """Raises a ValueError that says what to install when imageio or its ffmpeg wheel is missing (before a run
    whose every trial would break on it)."""
    try:
        import imageio.v2  # noqa: F401
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as e:
        raise ValueError(f"rollout videos need imageio and imageio-ffmpeg (the 'sim' extra): {e}") from None


class Recorder:
    """Records an environment's control steps into an MP4 until :meth:`close`.

    Args:
        env: The :class:`~affordkb.sim.env.AffordEnv` (with an offscreen renderer). The recorder becomes its step
            hook at once and takes a first frame (the scene before anything moves).
        path: The .mp4 file to write (its folder is made).
        camera: The scene camera to film from (the agent's: the one perception uses first).
        params: Frame rate, size and overlay settings (default: ``video.json``).

    Attributes:
        frames: Frames written so far.
        fps: Playback rate: the control rate over ``every``, so the video plays in simulated real time.
    """

    def __init__(self, env, path: str | Path, camera: str = "agentview", params: VideoParams | None = None) -> None:
        require_writer()
        import imageio.v2 as imageio

        from affordkb.sim.camera import Cameras
        from affordkb.sim.skills import set_step_hook

        self.p = p = params or video_params()
        self.path = Path(path)
        if self.path.suffix.lower() != ".mp4":
            raise ValueError(f"a video is an .mp4 file, not {self.path.name!r}")
        if getattr(env, "step_hook", None) is not None:
            raise RuntimeError("the environment is being recorded already (it has a step hook)")
        self.env, self.camera = env, camera
        # Its own renderer settings and no depth noise: the perception cameras' noise streams stay untouched.
        self.cameras = Cameras(env, width=p.width, height=p.height, fast=p.fast)
        if camera not in self.cameras.names:
            raise KeyError(f"unknown camera {camera!r}; cameras: {self.cameras.names}")
        self.fps = float(env.control_freq) / p.every
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = imageio.get_writer(str(self.path), format="FFMPEG", fps=self.fps, codec=p.codec,
                                          quality=p.quality, macro_block_size=2, ffmpeg_log_level="error")
        self.frames = 0
        self._calls = 0
        self._monitors: list = []
        self._seen: dict[int, int] = {}  # id(monitor) -> triggers already shown
        self._plans: list = []
        self._time = float(env.sim.data.time)
        self._skill, self._step = "start", 0
        self._grasp_for = None  # the commanded grasp last named
        self._grasp_text = ""
        self._marker: tuple[np.ndarray, float] | None = None  # the planned grasp (4x4) and its half width
        self._trigger, self._trigger_until = "", -np.inf
        self._closed = False
        try:
            self.frame()
        except BaseException:
            self._writer.close()
            raise
        set_step_hook(env, self)

    # -- what the overlay knows ---------------------------------------------------------------------------------
    def watch(self, monitor):
        """Show this execution monitor's largest risk and its triggers from now on; returns the monitor."""
        self._monitors.append(monitor)
        self._seen[id(monitor)] = len(monitor.triggers)
        return monitor

    def planned(self, plan):
        """Name the pick's grasp by this plan's candidates (id, part, score); returns the plan."""
        if plan is not None and getattr(plan, "ranked", None):
            self._plans.append(plan)
        return plan

    # -- the step hook -------------------------------------------------------------------------------------------
    def __call__(self, env, status) -> None:
        self._calls += 1
        self._time = float(env.sim.data.time)
        self._skill, self._step = status.skill, status.step
        self._name_grasp(status.grasp)
        fired = self._new_triggers()
        if fired or status.stopped or self._calls % self.p.every == 0:
            self.frame()

    def _name_grasp(self, grasp) -> None:
        if grasp is None:
            self._marker = None
            return
        if grasp is self._grasp_for:
            return
        self._grasp_for = grasp
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = grasp.rot, grasp.pos
        best, best_d = None, self.p.match_tolerance
        for plan in reversed(self._plans):  # the newest plan first (a replan's)
            for c in plan.ranked:
                d = float(np.linalg.norm(c.pose[:3, 3] - grasp.pos))
                if d <= best_d:
                    best, best_d = (plan, c), d
        if best is None:
            self._grasp_text = "grasp: not a planned candidate"
            self._marker = (pose, self.p.open_half_width)
            return
        plan, c = best
        self._grasp_text = f"grasp #{c.id} on the {c.part}, score {plan.score_of(c):.2f} ({plan.method})"
        self._marker = (c.pose, max(c.width / 2, 0.005))

    def _new_triggers(self) -> bool:
        fired = False
        for m in self._monitors:
            n = len(m.triggers)
            if n > self._seen[id(m)]:
                self._seen[id(m)] = n
                self._trigger, self._trigger_until = f"TRIGGER: {m.triggers[-1].reason}", self._time + \
                    self.p.trigger_seconds
                fired = True
        return fired

    # -- frames --------------------------------------------------------------------------------------------------
    def frame(self, caption: str = "") -> np.ndarray:
        """Render one frame now, draw the overlay (and ``caption`` at the bottom), write it; returns it."""
        view = self.cameras.render(self.camera, rgb=True, depth=False, segmentation=False)
        img = np.ascontiguousarray(view.rgb)
        if self._marker is not None and self._skill in self.p.marker_phases:
            self._draw_grasp(img, view, *self._marker)
        lines = [(f"t {self._time:5.2f} s  {self._skill} (step {self._step})", WHITE)]
        if self._grasp_text:
            lines.append((self._grasp_text, GREEN))
        risk = self._risk_text()
        if risk:
            lines.append((risk, YELLOW))
        self._text(img, lines, top=True)
        bottom = []
        if self._trigger and self._time <= self._trigger_until:
            bottom.append((self._trigger, RED))
        if caption:
            bottom.append((caption, CYAN))
        if bottom:
            self._text(img, bottom, top=False)
        self._writer.append_data(img)
        self.frames += 1
        return img

    def _risk_text(self) -> str:
        # The newest monitor is the one on the control loop (each attempt and each carry makes its own); paused, as
        # while the hand rises after a trigger, it has nothing to say.
        if not self._monitors or not getattr(self._monitors[-1], "enabled", True):
            return ""
        m = self._monitors[-1]
        edges = list(getattr(m, "last_edges", ()))
        if not edges:
            return f"monitor: no risk edge (threshold {m.threshold:.2f})"
        e = max(edges, key=lambda e: e.risk)
        return f"max risk {e.risk:.2f} towards {e.target} (threshold {m.threshold:.2f})"

    def _text(self, img: np.ndarray, lines: list[tuple[str, tuple]], top: bool) -> None:
        """Text lines on a dark band at the top or the bottom, wrapped to the frame's width."""
        import cv2

        font, scale, lh = cv2.FONT_HERSHEY_SIMPLEX, self.p.font_scale, self.p.line_height
        w = img.shape[1]
        rows = [(part, color) for text, color in lines for part in _wrap(text, w - 8, font, scale)]
        h = lh * len(rows) + 4
        y0 = 0 if top else img.shape[0] - h
        band = img[y0:y0 + h]
        band[:] = (band.astype(np.float32) * 0.35).astype(np.uint8)
        for i, (text, color) in enumerate(rows):
            cv2.putText(img, text, (4, y0 + lh * (i + 1)), font, scale, color, 1, cv2.LINE_AA)

    def _draw_grasp(self, img: np.ndarray, view, pose: np.ndarray, half: float) -> None:
        """The gripper at the planned grasp: two fingers either side of the grip site, the palm, the approach."""
        import cv2

        x, z, o = pose[:3, 0], pose[:3, 2], pose[:3, 3]
        length = self.p.finger_length
        tips = [o + half * x, o - half * x]
        bases = [t - length * z for t in tips]
        palm = o - length * z
        segments = [(tips[0], bases[0]), (tips[1], bases[1]), (bases[0], bases[1]), (palm, palm - length * z)]
        for a, b in segments:
            pa, pb = _project(view, a), _project(view, b)
            if pa is not None and pb is not None:
                cv2.line(img, pa, pb, GREEN, 2, cv2.LINE_AA)

    # -- the end -------------------------------------------------------------------------------------------------
    def close(self, caption: str = "", last_frame: bool = True) -> Path:
        """A last frame with ``caption`` held ``hold_seconds`` (with ``last_frame``), then the file is finished and
        the hook removed."""
        from affordkb.sim.skills import set_step_hook

        if self._closed:
            return self.path
        self._closed = True
        if getattr(self.env, "step_hook", None) is self:
            set_step_hook(self.env, None)
        try:
            if last_frame:
                last = self.frame(caption)
                for _ in range(max(0, round(self.p.hold_seconds * self.fps) - 1)):
                    self._writer.append_data(last)
                    self.frames += 1
        finally:
            self._writer.close()
        return self.path


def _project(view, point: np.ndarray) -> tuple[int, int] | None:
    """The pixel of a world point in a frame (OpenCV camera axes; pixel centres at +0.5), None behind it."""
    t = view.extrinsics
    p = t[:3, :3].T @ (np.asarray(point, dtype=float) - t[:3, 3])
    if p[2] <= 1e-6:
        return None
    k = view.intrinsics
    u, v = k[0, 0] * p[0] / p[2] + k[0, 2] - 0.5, k[1, 1] * p[1] / p[2] + k[1, 2] - 0.5
    if not (np.isfinite(u) and np.isfinite(v)) or abs(u) > 1e5 or abs(v) > 1e5:
        return None
    return int(round(u)), int(round(v))


def _wrap(text: str, width: int, font, scale: float) -> list[str]:
    """``text`` in lines no wider than ``width`` pixels, broken at spaces."""
    import cv2

    out, line = [], ""
    for word in text.split():
        trial = f"{line} {word}" if line else word
        if line and cv2.getTextSize(trial, font, scale, 1)[0][0] > width:
            out.append(line)
            line = word
        else:
            line = trial
    return out + [line] if line else out
