"""LIBERO's environment for a BDDL file, driven by our skills and seen by our cameras.

The environment is LIBERO's own problem class (``TASK_MAPPING[problem_name]``: its arena, objects, mounted
Panda, placements and ``_check_success``), built as LIBERO's ``ControlEnv`` builds it, but with the controller
our skills command (absolute world-frame OSC poses, :func:`affordkb.sim.env.absolute_osc_config`) in place of
LIBERO's delta OSC, and no camera observations rendered on every step (our cameras render when asked).
:class:`LiberoEnv` adds what our skills and cameras read of an environment: the simulation parameters, the
segmentation lookups (geom -> object and part) and the robot's guard for perceived runs.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np

from affordkb.sim.libero.install import activate
from affordkb.sim.oracle import outside
from affordkb.sim.params import SimParams, default_params
from affordkb.sim.poses import RootBodyPoses

CAMERAS = ("agentview", "robot0_eye_in_hand")  # LIBERO's two cameras
BODY = "body"  # the one part of an object no annotation splits further
SUPPORTS = ("table", "kitchen_table", "living_room_table", "study_table", "floor")  # LIBERO's support fixtures


class LiberoEnv(RootBodyPoses):
    """LIBERO's environment for one BDDL file (``inner``), with the attributes our skills and cameras use.

    Args:
        bddl_file: A LIBERO BDDL file (LIBERO's dialect).
        params: Our simulation parameters (control gains, skills); LIBERO's own control rate is 20 Hz and must
            equal ``params.control.freq``.
        camera_names: Cameras the offscreen renderer keeps ready.
    """

    def __init__(self, bddl_file: Path | str, params: SimParams | None = None,
                 camera_names: tuple[str, ...] = CAMERAS) -> None:
        activate()
        from libero.libero.envs import TASK_MAPPING, bddl_utils

        from affordkb.sim.env import absolute_osc_config

        _stand_floor_robots_on_a_null_mount()
        self.params = params or default_params()
        self.bddl_file = Path(bddl_file)
        info = bddl_utils.get_problem_info(str(self.bddl_file))
        self.problem_name, self.language = info["problem_name"], info["language_instruction"]
        if self.problem_name not in TASK_MAPPING:
            raise ValueError(f"{self.bddl_file}: LIBERO has no problem class {self.problem_name!r}; known: "
                             f"{', '.join(sorted(TASK_MAPPING))}")
        self.perceived_run = False
        self.step_hook = None
        self.judged_names: dict[str, str] = {}
        self.inner = _ours(TASK_MAPPING[self.problem_name])(
            str(self.bddl_file), robots=["Panda"], controller_configs=absolute_osc_config(),
            gripper_types="default", initialization_noise=None, use_camera_obs=False, has_renderer=False,
            has_offscreen_renderer=True, render_camera=None, control_freq=self.params.control.freq,
            horizon=10**9, ignore_done=True, hard_reset=False, camera_names=list(camera_names),
            camera_heights=128, camera_widths=128, renderer="mujoco")
        self._lookups()

    # -- what our skills and cameras read -----------------------------------------------------------------
    def __getattr__(self, name: str):
        # What our skills read of a robosuite environment (sim, robots, step, control_freq, its timesteps) is
        # LIBERO's environment's.
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def cur_time(self) -> float:
        return self.inner.cur_time

    @cur_time.setter
    def cur_time(self, t: float) -> None:  # the IK's joint moves (sim.arm) advance LIBERO's clock, not a copy
        self.inner.cur_time = t

    def robot_base(self) -> np.ndarray:
        """Where the robot's base stands (world, m): the robot's own state, not the scene's."""
        return self.sim.data.body_xpos[self.sim.model.body_name2id(self.robots[0].robot_model.root_body)].copy()

    @property
    def object_names(self) -> list[str]:
        """LIBERO's movable objects and fixtures, by their BDDL names."""
        return list(self.inner.objects_dict) + list(self.inner.fixtures_dict)

    def category_of(self, name: str) -> str:
        """The LIBERO category (asset name) of an object: ``akita_black_bowl_1`` -> ``akita_black_bowl``."""
        found = self.inner.objects_dict.get(name) or self.inner.fixtures_dict.get(name)
        if found is None:
            raise KeyError(f"no LIBERO object {name!r}; objects: {', '.join(self.object_names)}")
        return found.category_name

    def object_categories(self) -> dict[str, str]:
        """Each object's class in our vocabulary (local name; kb/libero.ttl), for the judge's pairing
        (:mod:`affordkb.sim.identity`)."""
        from affordkb.sim.libero.categories import class_of

        return {n: class_of(self.category_of(n))[0] for n in self.object_ids}

    def labels(self) -> dict[str, str]:
        """What a detector would call each object: its class's label ("bowl" for ``akita_black_bowl_1``)."""
        from affordkb.sim.libero.categories import class_of

        return {n: class_of(self.category_of(n))[1] for n in self.object_ids}

    def _lookups(self) -> None:
        """Segmentation lookups as AffordEnv has them: every geom of an object -> its id and its one part."""
        m = self.sim.model
        self.object_ids: dict[str, int] = {}
        self.part_ids: dict[tuple[str, str], int] = {}
        self.geom_to_object = np.zeros(m.ngeom + 1, dtype=np.int32)
        self.geom_to_part = np.zeros(m.ngeom + 1, dtype=np.int32)
        # The table or floor a scene stands on is the support the robot fits a plane to, not an object.
        bodies = {n: m.body_name2id(o.root_body) for n, o in
                  {**self.inner.objects_dict, **self.inner.fixtures_dict}.items()
                  if o.category_name not in SUPPORTS}
        self.body_ids = bodies
        owner = _body_owner(m, bodies)
        annotated = part_annotations()
        pid = 0
        part_of_body: dict[int, int] = {}
        for oid, name in enumerate(bodies, start=1):
            self.object_ids[name] = oid
            pid += 1
            self.part_ids[(name, BODY)] = pid
            parts = annotated.get(self.category_of(name), {}).get("parts", {})
            for suffix, part in parts.items():
                pid += 1
                self.part_ids[(name, part)] = pid
                top = m.body_name2id(f"{name}_{suffix}")
                for b in range(m.nbody):  # the part's body and every body below it
                    a = b
                    while a not in (top, 0):
                        a = int(m.body_parentid[a])
                    if a == top:
                        part_of_body[b] = pid
        for gid in range(m.ngeom):
            b = int(m.geom_bodyid[gid])
            name = owner.get(b)
            if name is not None:
                self.geom_to_object[gid] = self.object_ids[name]
                self.geom_to_part[gid] = part_of_body.get(b, self.part_ids[(name, BODY)])

    def support_at(self, z: float) -> None:
        """The robot's support is at height ``z`` (m; the perceived table or floor): the arm's IK keeps its links
        above it (``params.table``, which in our own scenes is the table we build)."""
        import dataclasses

        t = self.params.table
        self.params = dataclasses.replace(self.params, table=dataclasses.replace(t, offset=(*t.offset[:2], z)))

    # -- LIBERO's episode ---------------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """LIBERO's reset, which places the fixtures anew: its region samplers draw from numpy's global generator
        (which LIBERO's ``seed`` method seeds; robosuite 1.5 shadows that method with an attribute). An init state
        sets only the joints, not where a fixture without one stands: with ``seed`` the same trial gets the same
        scene in any process."""
        if seed is not None:
            np.random.seed(seed)
        self.inner.reset()

    def set_init_state(self, state: np.ndarray) -> None:
        """Put the simulation in one of LIBERO's fixed initial states, as LIBERO's ControlEnv does."""
        self.inner.sim.set_state_from_flattened(np.asarray(state, dtype=float))
        self.inner.sim.forward()
        self.inner._post_process()
        self.inner._update_observables(force=True)

    def state(self) -> np.ndarray:
        """The simulation state, flattened as LIBERO's init files hold it."""
        return self.inner.sim.get_state().flatten()

    def settle(self, steps: int) -> None:
        """Hold the arm's pose with the hand open for ``steps`` control steps (LIBERO's evaluations wait 10)."""
        from affordkb.sim.skills import hold_action

        a = hold_action(self)
        for _ in range(steps):
            self.step(a)

    def check_success(self) -> bool:
        """LIBERO's own success check (``_check_success``: the BDDL goal as LIBERO evaluates it): the judge's."""
        with outside("the judge: LIBERO's _check_success"):
            return bool(self.inner._check_success())

    def true_name(self, name: str) -> str:
        return self.judged_names.get(name, name)

    def close(self) -> None:
        self.inner.close()


@cache
def part_annotations() -> dict:
    """parts.json: the moving parts of LIBERO's articulated objects by LIBERO category (its "_why" says how)."""
    from affordkb.params_file import read_json

    return {k: v for k, v in read_json(Path(__file__).with_name("parts.json")).items() if not k.startswith("_")}


@cache
def _ours(problem_class):
    """LIBERO's problem class as our cameras need it rendered: no multisampling (it blends depth across object
    edges into points on neither object, and LIBERO's default is 4 samples) and a render context freed in its
    own GL context (:class:`affordkb.sim.env.OwnContextRenderer`), as AffordEnv has them."""
    from affordkb.sim.env import OwnContextRenderer

    class Rendered(problem_class):
        def _initialize_sim(self, xml_string=None):
            super()._initialize_sim(xml_string)
            self.sim.model.vis.quality.offsamples = 0  # read when the offscreen context is made, after this

        def _reset_internal(self):
            if self.has_offscreen_renderer and self.sim._render_context_offscreen is None:
                OwnContextRenderer(self.sim, device_id=self.render_gpu_device_id)
            super()._reset_internal()

    Rendered.__name__ = Rendered.__qualname__ = problem_class.__name__
    return Rendered


def _stand_floor_robots_on_a_null_mount() -> None:
    """LIBERO's floor problems stand the Panda on the ground (``OnTheGroundPanda``), whose model names no base
    (``default_base`` is None). robosuite 1.5 looks None up and calls the string of its error message ("'str'
    object is not callable"), and LIBERO passes ``base_types="default"`` itself, so the model is given
    robosuite's NullMount: a base with no geometry, which is what standing on the ground means."""
    from libero.libero.envs.robots.on_the_ground_panda import OnTheGroundPanda

    if OnTheGroundPanda.default_base.fget(None) is None:
        OnTheGroundPanda.default_base = property(lambda self: "NullMount")


def _body_owner(model, roots: dict[str, int]) -> dict[int, str]:
    """Each body id -> the object whose root body it hangs below (bodies of no object are left out)."""
    by_root = {bid: name for name, bid in roots.items()}
    owner: dict[int, str] = {}
    for b in range(model.nbody):
        a = b
        while a not in by_root and a != 0:
            a = int(model.body_parentid[a])
        if a in by_root:
            owner[b] = by_root[a]
    return owner
