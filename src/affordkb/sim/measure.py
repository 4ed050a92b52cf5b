"""Measurements for task runs: grasp held, slip, grip force, collisions, LIBERO goal predicates.

Definitions follow robosuite and LIBERO so that results compare:
- grasp held: at least one geom of each finger pad touches the object (robosuite ``_check_grasp``);
- On(a, b): a touches b, b's origin is not above a's, and their horizontal distance is under
  ``params.measure.on_xy_distance`` (3 cm);
- In(a, b): a touches b and a's origin lies inside b's region box;
- Open / Close: the fixture's joint position beyond its open / closed threshold.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from affordkb.sim.arm import grip_site
from affordkb.sim.oracle import oracle_read, outside


# -- contacts ---------------------------------------------------------------------------------------------
def _ids(env, names) -> np.ndarray:
    return np.array([env.sim.model.geom_name2id(n) for n in names], dtype=int)


def pad_geoms(env) -> tuple[np.ndarray, np.ndarray]:
    """Geom ids of the left and right finger pads."""
    cache = getattr(env, "_affordkb_pads", None)
    if cache is None:
        g = env.gripper.important_geoms
        cache = (_ids(env, g["left_fingerpad"]), _ids(env, g["right_fingerpad"]))
        env._affordkb_pads = cache
    return cache


def gripper_geoms(env) -> np.ndarray:
    cache = getattr(env, "_affordkb_gripper", None)
    if cache is None:
        cache = _ids(env, env.gripper.contact_geoms)
        env._affordkb_gripper = cache
    return cache


def table_geoms(env) -> np.ndarray:
    cache = getattr(env, "_affordkb_table", None)
    if cache is None:
        m = env.sim.model
        cache = np.array([i for i in range(m.ngeom) if (m.geom(i).name or "").startswith("table")], dtype=int)
        env._affordkb_table = cache
    return cache


def _contact_pairs(env) -> np.ndarray:
    oracle_read(env, "a contact query")
    d = env.sim.data
    n = d.ncon
    if n == 0:
        return np.zeros((0, 2), dtype=int)
    return np.stack([d.contact.geom1[:n], d.contact.geom2[:n]], axis=1)


def in_contact(env, geoms_a: np.ndarray, geoms_b: np.ndarray) -> bool:
    pairs = _contact_pairs(env)
    if len(pairs) == 0:
        return False
    a0, a1 = np.isin(pairs[:, 0], geoms_a), np.isin(pairs[:, 1], geoms_a)
    b0, b1 = np.isin(pairs[:, 0], geoms_b), np.isin(pairs[:, 1], geoms_b)
    return bool(np.any((a0 & b1) | (a1 & b0)))


def object_geoms(env, name: str) -> np.ndarray:
    if name == "table":
        return table_geoms(env)
    try:
        return env.object_geom_ids[name]
    except KeyError:
        raise KeyError(f"no object {name!r}; objects: {sorted(env.object_geom_ids)}") from None


def touching(env, a: str, b: str) -> bool:
    """True when any geom of object ``a`` touches any geom of object ``b`` ("table" allowed)."""
    return in_contact(env, object_geoms(env, a), object_geoms(env, b))


# -- grasp ---------------------------------------------------------------------------------------------------
def grasp_held(env, obj: str) -> bool:
    """Both finger pads touch the object (robosuite's ``_check_grasp`` definition)."""
    left, right = pad_geoms(env)
    geoms = object_geoms(env, obj)
    return in_contact(env, left, geoms) and in_contact(env, right, geoms)


@dataclass(frozen=True)
class GripForce:
    """Normal forces (N) of the left and right finger contacts on the object."""

    left: float
    right: float

    @property
    def mean(self) -> float:
        return (self.left + self.right) / 2


def grip_force(env, obj: str) -> GripForce:
    """Sums contact normal forces between each finger (pad and finger geoms) and the object."""
    oracle_read(env, "measure.grip_force")
    g = env.gripper.important_geoms
    left = _ids(env, g["left_finger"])
    right = _ids(env, g["right_finger"])
    geoms = object_geoms(env, obj)
    m, d = env.sim.model, env.sim.data
    out = np.zeros(6)
    f = {"l": 0.0, "r": 0.0}
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = c.geom1, c.geom2
        other = g2 if g1 in geoms else g1 if g2 in geoms else None
        if other is None:
            continue
        side = "l" if other in left else "r" if other in right else None
        if side is None:
            continue
        mujoco.mj_contactForce(m._model, d._data, i, out)
        f[side] += abs(out[0])
    return GripForce(f["l"], f["r"])


# -- slip -----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Slip:
    """Drift of the object's pose relative to the hand since tracking began (max and last)."""

    max_mm: float
    max_deg: float
    final_mm: float
    final_deg: float


class SlipTracker:
    """Tracks the object's pose in the grip-site frame; call :meth:`update` each control step. The judge's
    measurement (a trial's stability column), never a decision: it reads the simulator outside the guard."""

    def __init__(self, env, obj: str):
        self.env = env
        self.obj = obj
        self._sid = grip_site(env)
        self._ref = self._relative()
        self._max = (0.0, 0.0)
        self._last = (0.0, 0.0)

    def _relative(self) -> np.ndarray:
        d = self.env.sim.data
        hand = np.eye(4)
        hand[:3, :3] = d.site_xmat[self._sid].reshape(3, 3)
        hand[:3, 3] = d.site_xpos[self._sid]
        with outside("the judge: slip in the hand"):
            return np.linalg.inv(hand) @ self.env.object_pose_matrix(self.obj)

    def update(self) -> tuple[float, float]:
        rel = self._relative()
        dmm = float(np.linalg.norm(rel[:3, 3] - self._ref[:3, 3]) * 1000)
        ddeg = float(np.degrees(np.linalg.norm(Rotation.from_matrix(rel[:3, :3] @ self._ref[:3, :3].T).as_rotvec())))
        self._last = (dmm, ddeg)
        self._max = (max(self._max[0], dmm), max(self._max[1], ddeg))
        return self._last

    def result(self) -> Slip:
        return Slip(self._max[0], self._max[1], self._last[0], self._last[1])


# -- collisions -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Collision:
    """A contact between the hand (or the held object) and a non-target object."""

    source: str  # "gripper" or the held object's name
    other: str


def collisions(env, target: str | None = None, held: str | None = None) -> list[Collision]:
    """Contacts of the gripper, or of the held object, with objects other than the target.

    The table counts as a non-target for the gripper only (a held object may touch it while placing).
    """
    labels = env.geom_labels
    grip = set(gripper_geoms(env).tolist())
    held_ids = set(object_geoms(env, held).tolist()) if held else set()
    table = set(table_geoms(env).tolist())
    seen = set()
    out = []
    for g1, g2 in _contact_pairs(env):
        for a, b in ((g1, g2), (g2, g1)):
            if a in grip:
                src = "gripper"
            elif a in held_ids:
                src = held
            else:
                continue
            if b in grip or b in held_ids:
                continue
            if b in labels:
                other = labels[b].object
            elif b in table and src == "gripper":
                other = "table"
            else:
                continue
            if other in (target, held):
                continue
            if (src, other) not in seen:
                seen.add((src, other))
                out.append(Collision(src, other))
    return out


class DisplacementMonitor:
    """Remembers where the non-target movable objects were and reports those moved more than 1 cm (the judge's:
    it reads the simulator outside the guard)."""

    def __init__(self, env, exclude: tuple[str, ...] = (), threshold: float | None = None):
        self.env = env
        self.threshold = env.params.measure.displacement_threshold if threshold is None else threshold
        with outside("the judge: displacement"):
            self.start = {
                n: env.object_pose(n)[0]
                for n, o in env.objects.items()
                if o.model.movable and n not in exclude
            }

    def displacements(self) -> dict[str, float]:
        with outside("the judge: displacement"):
            return {n: float(np.linalg.norm(self.env.object_pose(n)[0] - p)) for n, p in self.start.items()}

    def displaced(self) -> dict[str, float]:
        return {n: d for n, d in self.displacements().items() if d > self.threshold}


# -- LIBERO goal predicates -----------------------------------------------------------------------------------------
def on(env, a: str, b: str) -> bool:
    """On(a, b): contact, b's origin not above a's, horizontal distance < 3 cm (b may be "table")."""
    if not touching(env, a, b):
        return False
    if b == "table":
        return True
    pa, pb = env.object_pose(a)[0], env.object_pose(b)[0]
    return bool(pb[2] <= pa[2] and np.linalg.norm(pa[:2] - pb[:2]) < env.params.measure.on_xy_distance)


def inside(env, a: str, b: str, region: str | None = None) -> bool:
    """In(a, b): contact and a's origin inside b's region (its first region unless named)."""
    model = env.objects[b].model
    if not model.regions:
        raise ValueError(f"{b} ({model.category}) has no region to be in")
    reg = model.region(region) if region else model.regions[0]
    if not touching(env, a, b):
        return False
    t = env.body_pose_matrix(b, reg.body)
    p = np.linalg.inv(t) @ np.append(env.object_pose(a)[0], 1.0)
    m = env.params.measure.in_margin
    return bool(np.all(p[:3] >= np.array(reg.lo) - m) and np.all(p[:3] <= np.array(reg.hi) + m))


def _joint_body(env, fixture: str) -> tuple[str, object]:
    for b in env.objects[fixture].model.bodies:
        if b.joint is not None:
            return b.name, b.joint
    raise ValueError(f"{fixture} has no joint to open or close")


def is_open(env, fixture: str) -> bool:
    body, joint = _joint_body(env, fixture)
    return abs(env.joint_position(fixture, body)) >= joint.open_above


def is_closed(env, fixture: str) -> bool:
    body, joint = _joint_body(env, fixture)
    return abs(env.joint_position(fixture, body)) <= joint.closed_below
