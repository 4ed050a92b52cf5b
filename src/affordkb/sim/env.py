"""The robosuite environment: a Panda at a table with the objects of a :class:`SceneLayout`."""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from robosuite.controllers import load_composite_controller_config
from robosuite.environments.manipulation.manipulation_env import ManipulationEnv
from robosuite.models.arenas import TableArena
from robosuite.models.tasks import ManipulationTask
from robosuite.utils.binding_utils import MjRenderContextOffscreen

from affordkb.sim.mjcf import PartObject
from affordkb.sim.oracle import oracle_read, outside
from affordkb.sim.params import SimParams, default_params
from affordkb.sim.poses import RootBodyPoses
from affordkb.sim.scene import SceneLayout

DEFAULT_CAMERAS = ("agentview", "frontview", "birdview")


def absolute_osc_config() -> dict:
    """Panda OSC_POSE taking absolute world-frame poses (see DESIGN.md: delta mode never corrects sag)."""
    cfg = load_composite_controller_config(controller="BASIC", robot="Panda")
    arm = cfg["body_parts"]["right"]
    arm["input_type"] = "absolute"
    arm["input_ref_frame"] = "world"
    return cfg


class OwnContextRenderer(MjRenderContextOffscreen):
    """robosuite's offscreen render context, freed in its own GL context.

    GL object names (framebuffers, textures) belong to a context, and robosuite frees a render context's
    MjrContext in whichever context is current: closing or collecting one environment while another's
    context was current deleted the other's framebuffers, whose next render read nothing ("the offscreen
    renderer returned no depth image"). Its EGL context's free() also releases the thread's current context.
    This one frees in its own context, then makes the one that was current current again.
    """

    def __del__(self):
        gl_ctx = getattr(self, "gl_ctx", None)
        previous = _current_egl()
        if previous is not None and _egl_handle(gl_ctx) == previous[3].address:
            previous = None  # ours was current: nothing to restore once it is gone
        try:
            if gl_ctx is not None:
                gl_ctx.make_current()
        except Exception:  # noqa: BLE001 - current on another thread, or gone: robosuite frees as it always did
            pass
        try:
            super().__del__()
        finally:
            if previous is not None:
                _make_egl_current(previous)

    def update_offscreen_size(self, width, height):
        self.gl_ctx.make_current()  # frees the MjrContext and makes a new one: in ours, not whichever is current
        super().update_offscreen_size(width, height)


def _current_egl():
    """The thread's current EGL (display, draw, read, context), or None: none is, or the backend is not EGL.

    Only EGL says portably which context is current. With OSMesa or GLFW the closing environment still frees
    in its own context, but leaves none current; Cameras makes its own current before every render anyway.
    """
    if os.environ.get("MUJOCO_GL", "").lower() != "egl":
        return None
    from mujoco.egl import egl_ext as EGL

    ctx = EGL.eglGetCurrentContext()
    if not ctx:
        return None
    surface = EGL.eglGetCurrentSurface
    return EGL.eglGetCurrentDisplay(), surface(EGL.EGL_DRAW), surface(EGL.EGL_READ), ctx


def _egl_handle(gl_ctx) -> int | None:
    ctx = getattr(gl_ctx, "_context", None)
    return getattr(ctx, "address", None) if ctx else None


def _make_egl_current(previous) -> None:
    from mujoco.egl import egl_ext as EGL

    display, draw, read, ctx = previous
    EGL.eglMakeCurrent(display, draw, read, ctx)


@dataclass(frozen=True)
class GeomLabel:
    """Which object and part a MuJoCo geom belongs to (ids start at 1; 0 is background)."""

    object_id: int
    part_id: int
    object: str
    part: str


class AffordEnv(RootBodyPoses, ManipulationEnv):
    """A single Panda facing a table, with part-annotated objects and fixtures from a layout.

    Args:
        layout: Models and initial poses.
        params: Simulation parameters (default: packaged ``params.json``).
        camera_names: Cameras to keep ready for offscreen rendering (rendered only when asked).
        msaa_samples: Offscreen multisampling. 0 (default) keeps depth and segmentation exact per
            pixel; multisampling blends depth across object edges into points that lie on neither.
        reward_scale: As robosuite's: the reward is scaled so that its maximum (success) is this; None: unscaled (1).
        reward_shaping: As robosuite's: short of success the reward is the task's progress in [0, 1), when
            :meth:`set_success` was given one; otherwise (and by default) the reward is sparse.
        **kwargs: Passed to robosuite's ``ManipulationEnv``.
    """

    def __init__(self, layout: SceneLayout, params: SimParams | None = None,
                 camera_names: tuple[str, ...] = DEFAULT_CAMERAS, msaa_samples: int = 0,
                 reward_scale: float | None = 1.0, reward_shaping: bool = False, **kwargs):
        self.layout = layout
        self.reward_scale, self.reward_shaping = reward_scale, reward_shaping
        self._success: Callable[[AffordEnv], bool] | None = None
        self._progress: Callable[[AffordEnv], float] | None = None
        self.msaa_samples = msaa_samples
        self.params = params or default_params()
        self.objects: dict[str, PartObject] = {}
        # The judge's: which simulated object each perceived name is (sim.identity), set after each look.
        self.judged_names: dict[str, str] = {}
        defaults = dict(
            robots="Panda",
            controller_configs=absolute_osc_config(),
            gripper_types="default",
            initialization_noise=None,
            use_camera_obs=False,
            has_renderer=False,
            has_offscreen_renderer=True,
            render_camera=None,
            control_freq=self.params.control.freq,
            lite_physics=True,
            horizon=10**9,
            ignore_done=True,
            hard_reset=False,  # keep one compiled model; resets then restore layout qpos exactly
            camera_names=list(camera_names),
            renderer="mujoco",
            seed=layout.seed,
        )
        defaults.update(kwargs)
        super().__init__(**defaults)

    # -- robosuite hooks ----------------------------------------------------------------------------
    def _load_model(self) -> None:
        super()._load_model()
        t = self.params.table
        robot = self.robots[0].robot_model
        robot.set_base_xpos(robot.base_xpos_offset["table"](t.full_size[0]))
        arena = TableArena(table_full_size=t.full_size, table_friction=t.friction,
                           table_offset=np.array(t.offset))
        arena.set_origin([0, 0, 0])
        self.objects = {}
        for m in self.layout.models:
            obj = PartObject(m, self.params)
            if not m.movable:  # fixtures are welded where the layout puts them
                pl = self.layout.placement(m.name)
                obj.get_obj().set("pos", " ".join(map(str, pl.pos)))
                obj.get_obj().set("quat", " ".join(map(str, pl.quat)))
            self.objects[m.name] = obj
        self.model = ManipulationTask(
            mujoco_arena=arena,
            mujoco_robots=[robot],
            mujoco_objects=list(self.objects.values()),
        )

    def _initialize_sim(self, xml_string=None) -> None:
        super()._initialize_sim(xml_string)
        # Read when the offscreen context is created, which robosuite does after this.
        self.sim.model.vis.quality.offsamples = self.msaa_samples

    def _setup_references(self) -> None:
        super()._setup_references()
        m = self.sim.model
        self.body_ids = {n: m.body_name2id(o.root_body) for n, o in self.objects.items()}
        self.geom_labels: dict[int, GeomLabel] = {}
        self.part_ids: dict[tuple[str, str], int] = {}
        self.object_ids: dict[str, int] = {}
        self.object_geom_ids: dict[str, np.ndarray] = {}
        pid = 0
        for oid, (name, obj) in enumerate(self.objects.items(), start=1):
            self.object_ids[name] = oid
            contact = []
            for part in obj.model.parts:
                pid += 1
                self.part_ids[(name, part.name)] = pid
                for visual in (False, True):
                    for g in obj.part_geoms(part.name, visual=visual):
                        gid = m.geom_name2id(g)
                        self.geom_labels[gid] = GeomLabel(oid, pid, name, part.name)
                        if not visual:
                            contact.append(gid)
            self.object_geom_ids[name] = np.array(contact, dtype=int)
        # Lookup arrays for segmentation: geom id -> object id / part id (0 = not an object).
        self.geom_to_object = np.zeros(m.ngeom + 1, dtype=np.int32)
        self.geom_to_part = np.zeros(m.ngeom + 1, dtype=np.int32)
        for gid, lab in self.geom_labels.items():
            self.geom_to_object[gid] = lab.object_id
            self.geom_to_part[gid] = lab.part_id

    def _reset_internal(self) -> None:
        if self.has_offscreen_renderer and self.sim._render_context_offscreen is None:
            # robosuite would make a plain MjRenderContextOffscreen here; ours frees itself safely.
            OwnContextRenderer(self.sim, device_id=self.render_gpu_device_id)
        super()._reset_internal()
        for pl in self.layout.placements:
            obj = self.objects[pl.name]
            if obj.free_joint is not None:
                self.sim.data.set_joint_qpos(obj.free_joint, np.concatenate([pl.pos, pl.quat]))
                self.sim.data.set_joint_qvel(obj.free_joint, np.zeros(6))
        self.sim.forward()

    def set_success(self, success: Callable[[AffordEnv], bool] | None,
                    progress: Callable[[AffordEnv], float] | None = None) -> None:
        """The task's success test (and, for shaped rewards, its progress in [0, 1]), each called with this
        environment; the task layer builds them from a goal (``affordkb.tasks.goals.goal_success``). None: no task,
        never successful. They persist across resets."""
        self._success, self._progress = success, progress

    def reward(self, action=None) -> float:
        """robosuite's sparse reward: 1 when the task succeeds (:meth:`_check_success`), else 0, or with
        ``reward_shaping`` the task's progress; scaled so that success earns ``reward_scale``."""
        reward = 0.0
        if self._check_success():
            reward = 1.0
        elif self.reward_shaping and self._progress is not None:
            with outside("the judge: the task's progress (the shaped reward)"):
                reward = min(max(float(self._progress(self)), 0.0), 1.0)
        if self.reward_scale is not None:
            reward *= self.reward_scale
        return reward

    def _check_success(self) -> bool:
        """Whether the task set by :meth:`set_success` holds now (False without one).

        The judge reads the simulator's state, in a perceived run too (:mod:`affordkb.sim.oracle`): what it answers
        is the experimenter's, never an input to the robot's decisions."""
        if self._success is None:
            return False
        with outside("the judge: the task's success (reward, _check_success)"):
            return bool(self._success(self))

    # -- convenience ----------------------------------------------------------------------------------
    @property
    def gripper(self):
        return self.robots[0].gripper["right"]

    def true_name(self, name: str) -> str:
        """The simulator's name of the object the robot calls ``name`` (the judge's reading, sim.identity): what
        the judge measures of an object the robot names, it measures on this one."""
        return self.judged_names.get(name, name)

    def body_pose_matrix(self, obj: str, body: str = "main") -> np.ndarray:
        oracle_read(self, "env.body_pose_matrix")
        bid = self.sim.model.body_name2id(self.objects[obj].body_name(body))
        t = np.eye(4)
        t[:3, :3] = self.sim.data.body_xmat[bid].reshape(3, 3)
        t[:3, 3] = self.sim.data.body_xpos[bid]
        return t

    def joint_position(self, obj: str, body: str) -> float:
        oracle_read(self, "env.joint_position")
        return float(self.sim.data.get_joint_qpos(self.objects[obj].joint_of(body)))

    def set_joint_position(self, obj: str, body: str, q: float) -> None:
        self.sim.data.set_joint_qpos(self.objects[obj].joint_of(body), q)
        self.sim.forward()

    def part_world_point(self, obj: str, part: str) -> np.ndarray:
        """Mean of the world positions of a part's geoms (a handy grasp target)."""
        oracle_read(self, "env.part_world_point")
        ids = [self.sim.model.geom_name2id(g) for g in self.objects[obj].part_geoms(part)]
        return self.sim.data.geom_xpos[ids].mean(axis=0)

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised so far (name -> count), e.g. contact buffer full or bad qacc."""
        import mujoco

        out = {}
        for i in range(len(mujoco.mjtWarning.__members__) - 1):
            n = int(self.sim.data.warning[i].number)
            if n:
                out[mujoco.mjtWarning(i).name] = n
        return out

    def settle(self, steps: int | None = None) -> None:
        """Lets objects come to rest with the arm holding its pose and the gripper open."""
        from affordkb.sim.skills import hold_action

        a = hold_action(self)
        for _ in range(steps or self.params.scene.settle_steps):
            self.step(a)


def make_env(layout: SceneLayout, params: SimParams | None = None, **kwargs) -> AffordEnv:
    """Builds the environment and resets it to the layout's initial state."""
    env = AffordEnv(layout, params=params, **kwargs)
    env.reset()
    return env
