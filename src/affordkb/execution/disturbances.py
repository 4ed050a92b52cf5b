"""Disturbances that test the execution monitor: perception pose noise, a pushed neighbour, arm error.

- :class:`PoseNoise` perturbs the object poses the monitor perceives (a pipeline or monitor option);
- :class:`Push` is a step callback that moves a neighbour once, mid-execution (free-joint qpos or qvel);
- :class:`ArmError` offsets the pose the arm is commanded to grasp at (a pipeline option).

Each is seeded, so a trial sees the same disturbance every time it is run. Each registers itself
(:func:`register_disturbance`) under the name a task run asks for it by (``affordkb run --disturb noise``),
with a description and the dataclass of its settings (sizes, from the run's parameters), and makes itself for
one trial (``for_trial``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from affordkb.params_file import ParamsError, typed
from affordkb.sim.oracle import outside


@dataclass(frozen=True)
class Situation:
    """What a trial's disturbances are made for: the scene (an AffordEnv), the object picked, the trial's seed
    and its random stream (drawn from by the disturbances in the order they are named), and the planned grasp
    (a 4x4 grip-site pose, or None without a plan)."""

    env: Any
    obj: str
    seed: int
    rng: np.random.Generator
    grasp: np.ndarray | None = None


class Disturbance(Protocol):
    """What a registered disturbance class has."""

    name: ClassVar[str]  # what a run calls it (--disturb NAME)
    description: ClassVar[str]
    settings: ClassVar[type]  # the dataclass of its settings

    @classmethod
    def for_trial(cls, settings: Any, at: Situation) -> Any:
        """The disturbance for one trial, or None when the scene has nothing to apply it to."""
        ...


class UnknownDisturbance(LookupError):
    """A disturbance name nobody registered; the message names the registered ones."""


DISTURBANCES: dict[str, type[Disturbance]] = {}


def register_disturbance(cls: type[Disturbance]) -> type[Disturbance]:
    """Class decorator: registers a disturbance class under its ``name`` (in definition order)."""
    if cls.name in DISTURBANCES:
        raise ValueError(f"disturbance {cls.name!r} is registered twice: {DISTURBANCES[cls.name]} and {cls}")
    DISTURBANCES[cls.name] = cls
    return cls


def disturbance(name: str) -> type[Disturbance]:
    """The disturbance class registered under ``name``."""
    try:
        return DISTURBANCES[name]
    except KeyError:
        raise UnknownDisturbance(f"unknown disturbance {name!r}; disturbances: {', '.join(DISTURBANCES)}") from None


def disturbance_settings(raw: dict[str, Any], file: Path | str, where: str) -> dict[str, Any]:
    """Every registered disturbance's settings from a parameters file's section keyed by disturbance name
    (``where``: the section's key); a name unknown or missing there is a ParamsError."""
    named = {k: v for k, v in raw.items() if not k.startswith("_")}
    for name in named:
        if name not in DISTURBANCES:
            key = f"{where}.{name}"
            raise ParamsError(f"{file}: unknown key {key!r} (disturbances: {', '.join(DISTURBANCES)})")
    for name in DISTURBANCES:
        if name not in named:
            key = f"{where}.{name}"
            raise ParamsError(f"{file}: missing key {key!r}: the settings of disturbance {name!r}")
    return {name: typed(cls.settings, named[name], file, f"{where}.{name}") for name, cls in DISTURBANCES.items()}


@dataclass(frozen=True)
class NoiseSettings:
    sigma_m: float  # per axis on position
    sigma_deg: float  # per axis on rotation


@dataclass(frozen=True)
class PushSettings:
    distance_m: float  # a shove toward the object when no neighbour can be pushed into the path
    step: tuple[int, int]  # the control step it happens at is drawn from [step[0], step[1])


@dataclass(frozen=True)
class ArmSettings:
    offset_m: float


@register_disturbance
@dataclass
class PoseNoise:
    """Gaussian noise on perceived object poses: sigma_m per axis on position, sigma_deg per axis on rotation."""

    name: ClassVar[str] = "noise"
    description: ClassVar[str] = "Gaussian noise on the poses the monitor perceives"
    settings: ClassVar[type] = NoiseSettings

    sigma_m: float
    sigma_deg: float = 0.0
    seed: int = 0
    rng: np.random.Generator = field(init=False, repr=False)

    @classmethod
    def for_trial(cls, settings: NoiseSettings, at: Situation) -> PoseNoise:
        return cls(settings.sigma_m, settings.sigma_deg, seed=at.seed)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)

    def perturb(self, pose: np.ndarray) -> np.ndarray:
        """A noisy copy of a 4x4 world pose."""
        # Imported here: the command line reads this module's registry for its help, and scipy.spatial takes
        # longer to import than the rest of the command line.
        from scipy.spatial.transform import Rotation

        out = pose.copy()
        out[:3, 3] += self.rng.normal(0.0, self.sigma_m, 3)
        if self.sigma_deg > 0:
            rv = np.radians(self.rng.normal(0.0, self.sigma_deg, 3))
            out[:3, :3] = Rotation.from_rotvec(rv).as_matrix() @ pose[:3, :3]
        return out


@register_disturbance
@dataclass
class Push:
    """Moves ``neighbour`` once, at control step ``at_step`` of the running Skills.

    ``offset`` (m, world) is added to its free joint's position (a sudden shove); ``velocity`` (m/s,
    world) is set as its free joint's linear velocity (a push it then slides under). ``fired_at`` is the
    step it happened (None before); :meth:`rearm` lets it fire again (after a scene reset).
    """

    name: ClassVar[str] = "push"
    description: ClassVar[str] = "a neighbour shoved into the open fingers' path to the planned grasp, mid-approach"
    settings: ClassVar[type] = PushSettings

    neighbour: str
    at_step: int
    offset: tuple[float, float, float] | None = None
    velocity: tuple[float, float, float] | None = None
    fired_at: int | None = None

    def __post_init__(self) -> None:
        if (self.offset is None) == (self.velocity is None):
            raise ValueError("give a Push either an offset or a velocity")

    @classmethod
    @outside("the experimenter: choosing a push")
    def for_trial(cls, settings: PushSettings, at: Situation) -> Push | None:
        """At a step drawn from the trial's stream, the neighbour that can get there soonest shoved into the open
        fingers' path to the planned grasp (:func:`push_into_path`), or, when none can, the nearest neighbour
        shoved toward the object; None when nothing else in the scene moves."""
        env, obj = at.env, at.obj
        step = int(at.rng.integers(*settings.step))
        push = None
        if at.grasp is not None:
            push = push_into_path(env, obj, at.grasp, step, env.params.control.pregrasp_standoff)
        if push is None:
            others = [n for n, o in env.objects.items() if o.model.movable and n != obj]
            if not others:
                return None
            here = env.object_pose(obj)[0]
            near = min(others, key=lambda n: float(np.linalg.norm(env.object_pose(n)[0][:2] - here[:2])))
            push = cls.toward(env, near, here, settings.distance_m, step)
        return push

    @classmethod
    @outside("the experimenter: aiming a push")
    def toward(cls, env, neighbour: str, point, distance: float, at_step: int) -> Push:
        """A shove of ``distance`` (m) horizontally from the neighbour's origin toward ``point`` (world)."""
        d = np.asarray(point, dtype=float)[:2] - env.object_pose(neighbour)[0][:2]
        d = d / np.linalg.norm(d)
        return cls(neighbour, at_step, offset=(float(d[0] * distance), float(d[1] * distance), 0.0))

    def __call__(self, skills, skill: str) -> bool:
        if self.fired_at is None and skills.steps >= self.at_step:
            self.apply(skills.env)
            self.fired_at = skills.steps
        return False  # a disturbance never stops the skill itself

    @outside("the experimenter: a push")
    def apply(self, env) -> None:
        joint = env.objects[self.neighbour].free_joint
        if joint is None:
            raise ValueError(f"{self.neighbour} is fixed: it has no free joint to push")
        d = env.sim.data
        if self.offset is not None:
            q = np.array(d.get_joint_qpos(joint), dtype=float)
            q[:3] += self.offset
            d.set_joint_qpos(joint, q)
            d.set_joint_qvel(joint, np.zeros(6))
        else:
            v = np.array(d.get_joint_qvel(joint), dtype=float)
            v[:3] = self.velocity
            d.set_joint_qvel(joint, v)
        env.sim.forward()

    def rearm(self) -> None:
        self.fired_at = None


@register_disturbance
@dataclass
class ArmError:
    """An execution error of the arm: the grasp it is commanded to is off by ``offset_m``.

    The offset is horizontal, in a direction drawn from ``seed`` (or ``direction``, world), and applies to
    the whole pick (pre-grasp, approach, close, lift follow the offset grasp): the arm goes where the
    error sends it while the monitor still expects the planned path.
    """

    name: ClassVar[str] = "arm"
    description: ClassVar[str] = "the arm's grasp pose off by a few millimetres in a random horizontal direction"
    settings: ClassVar[type] = ArmSettings

    offset_m: float
    seed: int = 0
    direction: tuple[float, float, float] | None = None

    @classmethod
    def for_trial(cls, settings: ArmSettings, at: Situation) -> ArmError:
        return cls(settings.offset_m, seed=at.seed)

    @property
    def offset(self) -> np.ndarray:
        if self.direction is not None:
            d = np.asarray(self.direction, dtype=float)
        else:
            a = np.random.default_rng(self.seed).uniform(0.0, 2 * np.pi)
            d = np.array([np.cos(a), np.sin(a), 0.0])
        return self.offset_m * d / np.linalg.norm(d)

    def apply(self, pose):
        """The commanded pose: a :class:`~affordkb.sim.skills.Pose` shifted by the error."""
        return pose.shifted(self.offset)


@outside("the experimenter: aiming a push")
def push_into_path(env, obj: str, grasp: np.ndarray, at_step: int, standoff: float, clearance: float = 0.01,
                   max_shove: float = 0.12, neighbours=None, threshold: float | None = None) -> Push | None:
    """The shortest horizontal shove that puts a neighbour of `obj` into the open fingers' approach to
    `grasp` (4x4 grip-site pose, approaching from `standoff` back) while it stays `clearance` clear of
    every other object, and clear of `obj` by `clearance` more than the distance at which eq. 2 alone
    (no path) exceeds `threshold` (default tau_coll); None when no neighbour within `max_shove` can get there.

    For benchmarks of the monitor: "a neighbour pushed into the gripper's path" on any scene. A neighbour
    left nearer the object than that is not in the path but at it: the monitor stops every grasp of
    the object, and no replan can help.
    """
    from affordkb.geometry.bodies import body, box_gap, intersects, min_distance
    from affordkb.geometry.object_geometry import part_hulls
    from affordkb.grasp.gripper import PandaHand
    from affordkb.kb.params import param
    from affordkb.sim.poses import object_geometry

    tau = param("tau_coll") if threshold is None else threshold
    obj_clearance = math.log(1.0 / tau) / param("lambda_d") + clearance  # exp(-lambda_d d) = tau at the log

    hand = PandaHand.load()
    pre = grasp.copy()
    pre[:3, 3] -= standoff * grasp[:3, 2]
    # The fingers' sweep: they reach down to the object, and their boxes are tight (the palm's is not).
    fingers = [k != "palm" for k in hand.piece_kinds]
    ends = zip(hand.corners(pre, hand.usable_opening)[fingers], hand.corners(grasp, hand.usable_opening)[fingers])
    sweep = body("path", [np.vstack([a, b]) for a, b in ends])
    movable = [n for n in (neighbours or env.objects) if n != obj and env.objects[n].free_joint is not None]
    bodies = {n: body(n, part_hulls(object_geometry(env, n))) for n in env.objects}
    best: tuple[float, str, np.ndarray] | None = None
    for n in movable:
        b = bodies[n]
        for r in np.arange(0.01, max_shove + 1e-9, 0.01):
            if best is not None and r >= best[0]:
                break
            for a in np.linspace(0.0, 2 * np.pi, 24, endpoint=False):
                off = np.array([r * np.cos(a), r * np.sin(a), 0.0])
                delta = np.eye(4)
                delta[:3, 3] = off
                b.move(delta)
                clear = all(box_gap(b, o) >= gap or min_distance(b, o) >= gap
                            for m, o in bodies.items() if m != n
                            for gap in [obj_clearance if m == obj else clearance])
                if clear and intersects(sweep, b):
                    best = (float(r), n, off)
                    break
            if best is not None and best[1] == n:
                break
        b.move(np.eye(4))
    if best is None:
        return None
    return Push(best[1], at_step, offset=tuple(float(x) for x in best[2]))


def split(disturbances) -> tuple[list, PoseNoise | None, list[ArmError]]:
    """Step callbacks, the pose noise (at most one) and the arm errors among a list of disturbances."""
    steps, noise, arm = [], None, []
    for d in disturbances:
        if isinstance(d, PoseNoise):
            if noise is not None:
                raise ValueError("give at most one PoseNoise")
            noise = d
        elif isinstance(d, ArmError):
            arm.append(d)
        elif callable(d):
            steps.append(d)
        else:
            raise TypeError(f"not a disturbance: {d!r}")
    return steps, noise, arm
