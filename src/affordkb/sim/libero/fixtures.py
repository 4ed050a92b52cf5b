"""LIBERO's articulated fixtures as our skills drag them: a cabinet's drawers, the microwave's door, the stove's knob.

What a goal names (``wooden_cabinet_1_top_region``, ``microwave_1``, ``flat_stove_1``) is one of LIBERO's object
states; its joints, the ranges in which LIBERO calls it open, closed or on (the object's
``object_properties["articulation"]``), and the handle the hand takes are read here from LIBERO's model. This is
scripted on the simulator's state, as our own suite's fixture handling is (``tasks.executor._opener``): the
fixtures' joints and handles are not perceived. Where the hand takes each kind of fixture:

* a drawer (a slide): its handle bar, the drawer's part that stands out farthest along the way it opens, taken
  from the front with the fingers closing across the bar from above and below, so a pull or a push presses on it;
* a knob (a hinge the knowledge base calls Turnable): its grip, the knob's part that stands highest, from above,
  the fingers closing across its narrow side; the hand then turns about the knob's axis;
* a door (any other hinge): its handle, the door's part farthest from the hinge, from above at its upper end.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from affordkb.sim.oracle import outside
from affordkb.sim.skills import Pose, grasp_pose

#: LIBERO's name of each verb's ranges in ``object_properties["articulation"]``, and its own predicate's name.
VERBS = {"open": ("default_open_ranges", "is_open"), "close": ("default_close_ranges", "is_close"),
         "turnon": ("default_turnon_ranges", "turn_on"), "turnoff": ("default_turnoff_ranges", "turn_off")}


@dataclass(frozen=True)
class Articulation:
    """One joint of a LIBERO fixture, in the world, as the hand would drag it."""

    state: str        # the goal's object state (a region site or the object)
    fixture: str      # the LIBERO object the joint belongs to
    joint: str        # its joint's name in the model
    hinge: bool
    pivot: np.ndarray
    axis: np.ndarray  # the joint's coordinate grows along (slide) or about (hinge) it
    body: int         # the moving body's id

    def q(self, env) -> float:
        """The joint's coordinate now (read from the simulator: the fixture's state is not perceived)."""
        m = env.sim.model
        with outside("scripted: a fixture's joint, read from LIBERO's model"):
            return float(env.sim.data.qpos[m.jnt_qposadr[m.joint_name2id(self.joint)]])


@outside("scripted: a fixture's joint, read from LIBERO's model")
def articulation(env, state: str) -> Articulation:
    """The joint that moves what ``state`` names; ValueError naming it when it has none."""
    sites = env.object_sites_dict
    if state in sites:
        joints, fixture = list(sites[state].joints or []), sites[state].parent_name
    else:
        joints, fixture = list(getattr(env.get_object(state), "joints", []) or []), state
    m, d = env.sim.model, env.sim.data
    moving = [j for j in joints if m.jnt_type[m.joint_name2id(j)] in (2, 3)]  # slide, hinge (not the free joint)
    if not moving:
        raise ValueError(f"{state}: LIBERO's model gives it no joint to move")
    jid = m.joint_name2id(moving[0])
    body = int(m.jnt_bodyid[jid])
    rot = d.body_xmat[body].reshape(3, 3)
    return Articulation(state, fixture, moving[0], int(m.jnt_type[jid]) == 3,
                        d.body_xpos[body] + rot @ m.jnt_pos[jid], rot @ m.jnt_axis[jid], body)


@outside("scripted: a fixture's joint, read from LIBERO's model")
def moving_state(env, state: str) -> str:
    """The object state whose joints open what ``state`` names: a drawer's region itself, or, for a region with no
    joint of its own (a microwave's inside), its object (the microwave, by its door)."""
    site = env.object_sites_dict.get(state)
    if site is not None and not site.joints:
        return site.parent_name
    return state


@outside("the judge: LIBERO's own predicate on a fixture")
def holds(env, state: str, verb: str) -> bool:
    """LIBERO's own verdict on ``(verb state)``: is_open, is_close, turn_on, turn_off."""
    return bool(getattr(env.object_states_dict[state], VERBS[verb][1])())


def target(env, art: Articulation, verb: str, margin: float) -> float:
    """Where to drag the joint for ``verb``: into LIBERO's range for it, ``margin`` past the range's nearer end (at
    most its middle), and within the joint's limits."""
    ranges = env.get_object(art.fixture).object_properties["articulation"].get(VERBS[verb][0])
    if not ranges:
        raise ValueError(f"{art.fixture}: LIBERO gives no range in which it is '{verb}'")
    lo, hi = min(ranges), max(ranges)
    q = art.q(env)
    depth = min(margin, (hi - lo) / 2)
    goal = lo + depth if abs(q - lo) <= abs(q - hi) else hi - depth
    m = env.sim.model
    jlo, jhi = m.jnt_range[m.joint_name2id(art.joint)]
    return float(np.clip(goal, jlo, jhi))


def _collision_boxes(env, body: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(centre, rotation, half sizes) of the body's colliding geoms (boxes; a capsule as its bounding box)."""
    m, d = env.sim.model, env.sim.data
    out = []
    for g in np.flatnonzero(m.geom_bodyid == body):
        if not (m.geom_contype[g] or m.geom_conaffinity[g]):
            continue
        size = m.geom_size[g].copy()
        if m.geom_type[g] == 3:  # capsule: radius, half length along its z
            size = np.array([size[0], size[0], size[1] + size[0]])
        out.append((d.geom_xpos[g].copy(), d.geom_xmat[g].reshape(3, 3).copy(), size))
    if not out:
        raise ValueError(f"body {m.body_id2name(body)} has no colliding geom for a hand to take")
    return out


def _extent(rot: np.ndarray, half: np.ndarray, direction: np.ndarray) -> float:
    """Half the box's extent along ``direction``."""
    return float(np.abs(rot.T @ direction) @ half)


@outside("scripted: a fixture's handle, read from LIBERO's model")
def handle_grasp(env, art: Articulation, turnable: bool, grip_depth: float) -> Pose:
    """The hand's pose on the fixture's handle (see the module for which part and how)."""
    boxes = _collision_boxes(env, art.body)
    up = np.array([0.0, 0.0, 1.0])
    if not art.hinge:
        # The bar stands out the way the drawer opens: toward -axis where LIBERO's open range is negative.
        opens = env.get_object(art.fixture).object_properties["articulation"].get("default_open_ranges") or [1.0]
        out_dir = np.sign(np.mean(opens)) * art.axis / np.linalg.norm(art.axis)
        centre, rot, half = max(boxes, key=lambda b: float(b[0] @ out_dir) + _extent(b[1], b[2], out_dir))
        return grasp_pose(centre, -out_dir, up)
    if turnable:
        centre, rot, half = max(boxes, key=lambda b: float(b[0][2]) + _extent(b[1], b[2], up))
        top = float(centre[2]) + _extent(rot, half, up)
        # Close across the grip's narrow side: the horizontal box axis along which it is thinnest.
        horizontal = [(half[i], rot[:, i]) for i in range(3) if abs(rot[2, i]) < 0.5]
        closing = min(horizontal, key=lambda t: t[0])[1]
        return grasp_pose(np.array([centre[0], centre[1], top - min(grip_depth, _extent(rot, half, up))]),
                          -up, closing)
    radial = lambda b: np.linalg.norm(np.cross(b[0] - art.pivot, art.axis))  # noqa: E731
    centre, rot, half = max(boxes, key=radial)
    top = float(centre[2]) + _extent(rot, half, up)
    # Close along the door's normal (across the line from the hinge to the handle): a pull or a push along the arc
    # then presses on the bar.
    closing = np.cross(up, centre - art.pivot)
    closing /= max(float(np.linalg.norm(closing)), 1e-9)
    return grasp_pose(np.array([centre[0], centre[1], top - grip_depth]), -up, closing)


@outside("scripted: a fixture's handle, read from LIBERO's model")
def push_pose(env, art: Articulation, towards: float, finger_clear: float, tilt: float) -> Pose:
    """The closed hand's pose, its finger tips against the back of the handle at the handle's middle, as the joint
    moves toward ``towards`` (a joint coordinate): a push closes a drawer or a door without holding
    it. The hand points down, leaning ``tilt`` rad the way it pushes: from above, the arm's wrist stays clear of the
    table at a low drawer, and leaning, the hand's body trails behind its finger tips, clear of what stands out
    above the part pushed (the next drawer's handle)."""
    up = np.array([0.0, 0.0, 1.0])
    sign = np.sign(towards - art.q(env)) or 1.0
    boxes = _collision_boxes(env, art.body)

    def motion(centre: np.ndarray) -> np.ndarray:
        t = sign * (np.cross(art.axis, centre - art.pivot) if art.hinge else art.axis)
        t = np.array([t[0], t[1], 0.0])
        return t / max(float(np.linalg.norm(t)), 1e-9)

    # The handle: a door's part farthest from the hinge; a drawer's part that stands out farthest against the push.
    if art.hinge:
        centre, rot, half = max(boxes, key=lambda b: np.linalg.norm(np.cross(b[0] - art.pivot, art.axis)))
    else:
        t = motion(boxes[0][0])
        centre, rot, half = max(boxes, key=lambda b: -float(b[0] @ t) + _extent(b[1], b[2], -t))
    t = motion(centre)
    contact = centre - t * (_extent(rot, half, t) + finger_clear)
    return grasp_pose(contact, -up * np.cos(tilt) + t * np.sin(tilt), np.cross(up, t))


@outside("scripted placement: an object's region, read from LIBERO's model")
def open_part_of_region(env, state: str, cell: float, covered_only: bool = True) -> tuple[np.ndarray, float]:
    """Where in a region of an object or fixture (a drawer's inside, a caddy's compartment, a stove's cooking
    plate) something can be set down from above: the (x, y) of the cells, on a grid of ``cell`` m, of the part of
    the region that its own object does not cover from above (a drawer pulled out shows its front part), and the
    height of the region's top. A cell is covered when, looking straight down on it, the first of the object's
    geoms seen (visual meshes too) is higher than the region's middle: a cabinet's top over a drawer, a microwave's
    shell over its inside. ``covered_only`` False: every cell of the region (a plate to set something on).
    LookupError when all of it is covered."""
    import mujoco

    m, d = env.sim.model, env.sim.data
    sid = m.site_name2id(state)
    rot, half, centre = d.site_xmat[sid].reshape(3, 3), m.site_size[sid], d.site_xpos[sid]
    up = np.array([0.0, 0.0, 1.0])
    top = float(centre[2] + _extent(rot, half, up))
    reach = np.abs(rot) @ half
    xs = np.arange(centre[0] - reach[0], centre[0] + reach[0] + 1e-9, cell)
    ys = np.arange(centre[1] - reach[1], centre[1] + reach[1] + 1e-9, cell)
    cells = np.array([(x, y) for x in xs for y in ys])
    if not covered_only:
        return cells, top
    owner = env.object_ids[env.object_sites_dict[state].parent_name]
    raw_m, raw_d = m._model, d._data
    down = np.array([0.0, 0.0, -1.0])
    geom = np.zeros(1, dtype=np.int32)
    free = np.ones(len(cells), dtype=bool)
    for k, (x, y) in enumerate(cells):
        z = top + 1.0
        while True:
            dist = mujoco.mj_ray(raw_m, raw_d, np.array([x, y, z]), down, None, 1, -1, geom)
            if dist < 0 or z - dist <= centre[2]:
                break  # nothing, or nothing above the region's middle
            z -= dist
            if env.geom_to_object[geom[0]] == owner:
                free[k] = False
                break
            z -= 1e-4  # another object (one already in the region, the hand): look on below it
    if not free.any():
        raise LookupError(f"{state} is covered from above by the rest of its object: nothing can be set down in it "
                          "from above")
    return cells[free], top


@dataclass(frozen=True)
class Opening:
    """The way into a region covered from above (a microwave's inside): through its open side."""

    inward: np.ndarray   # horizontal unit vector, from the open side into the region
    middle: np.ndarray   # the region's middle on its floor
    depth: float         # from the open side to the middle, along inward


@outside("scripted placement: an object's region, read from LIBERO's model")
def opening(env, state: str) -> Opening:
    """The open side of a region whose object walls it in (the side of a microwave where its door is open): of the
    region's four horizontal sides, the one a ray from its middle leaves without meeting its object. LookupError
    when every side is walled (a closed door) or more than one is open (not walled in)."""
    import mujoco

    m, d = env.sim.model, env.sim.data
    sid = m.site_name2id(state)
    rot, half, centre = d.site_xmat[sid].reshape(3, 3), m.site_size[sid], d.site_xpos[sid].copy()
    owner = env.object_ids[env.object_sites_dict[state].parent_name]
    geom = np.zeros(1, dtype=np.int32)
    open_sides = []
    for axis in (np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        for sign in (1.0, -1.0):
            way = sign * axis
            reach = _extent(rot, half, way)
            start, hit = centre.copy(), False
            while True:
                dist = mujoco.mj_ray(m._model, d._data, start, way, None, 1, -1, geom)
                if dist < 0 or float((start + dist * way - centre) @ way) > reach + 0.05:
                    break
                if env.geom_to_object[geom[0]] == owner:
                    hit = True
                    break
                start = start + (dist + 1e-4) * way  # another object in the way (the mug inside): look past it
            if not hit:
                open_sides.append((way, reach))
    if len(open_sides) != 1:
        raise LookupError(f"{state} has {len(open_sides)} open sides (one is a way in under a cover)")
    way, reach = open_sides[0]
    floor = centre - np.array([0.0, 0.0, _extent(rot, half, np.array([0.0, 0.0, 1.0]))])
    return Opening(-way, floor, reach)
