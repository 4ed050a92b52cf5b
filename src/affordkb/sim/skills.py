"""Panda skills over OSC_POSE with absolute world-frame poses at the control rate (20 Hz).

Every skill returns an :class:`Outcome` and calls the optional step callback after each control step
(the execution monitor hooks in there; a callback that returns True stops the skill). An environment's step
hook (:func:`set_step_hook`: a video recorder) is told of every control step of every Skills on it, after the
callback, and only observes. Poses are of robosuite's grip site: the approach axis is the site's z axis, the
fingers close along its x axis.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from affordkb.sim import arm, measure
from affordkb.sim.gripper import finger_force, finger_width
from affordkb.sim.oracle import oracle_read, outside
from affordkb.sim.params import ControlParams, SkillParams

OPEN, CLOSE = -1.0, 1.0


@dataclass(frozen=True)
class Pose:
    """A gripper pose in the world frame: grip-site position and rotation matrix."""

    pos: np.ndarray
    rot: np.ndarray

    @property
    def approach(self) -> np.ndarray:
        return self.rot[:, 2]

    @property
    def closing(self) -> np.ndarray:
        return self.rot[:, 0]

    def shifted(self, offset) -> Pose:
        return Pose(np.asarray(self.pos, dtype=float) + np.asarray(offset, dtype=float), self.rot)


def grasp_pose(pos, approach, closing) -> Pose:
    """A gripper pose from its position, approach direction and finger-closing direction (world frame)."""
    z = np.asarray(approach, dtype=float)
    z = z / np.linalg.norm(z)
    x = np.asarray(closing, dtype=float)
    x = x - z * (x @ z)  # make the closing axis orthogonal to the approach
    x = x / np.linalg.norm(x)
    return Pose(np.asarray(pos, dtype=float), np.column_stack([x, np.cross(z, x), z]))


def top_down(pos, yaw: float = 0.0) -> Pose:
    """Gripper pointing down, fingers closing along the world direction (-sin yaw, cos yaw, 0).

    yaw 0 is the home pose's orientation without its ~7 degree tilt (fingers close along world y).
    """
    return grasp_pose(pos, (0.0, 0.0, -1.0), (-np.sin(yaw), np.cos(yaw), 0.0))


def flipped(pose: Pose) -> Pose:
    """The same grasp turned 180 degrees about its approach axis (equivalent for two symmetric fingers)."""
    return Pose(pose.pos, pose.rot @ np.diag([-1.0, -1.0, 1.0]))


class Reason(str, enum.Enum):
    """Why a skill ended."""

    OK = "ok"
    UNREACHED = "pose not reached in time"
    NO_GRASP = "fingers closed without holding the object"
    LOST_GRASP = "object slipped out of the hand"
    NOT_MOVED = "the joint did not reach its target"
    NO_IK = "no arm configuration reaches the pose"
    ABORTED = "stopped by the step callback"


@dataclass(frozen=True)
class Outcome:
    """Result of a skill: success or the reason it failed, with the control steps it took."""

    skill: str
    reason: Reason = Reason.OK
    steps: int = 0
    detail: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return self.reason is Reason.OK

    def __bool__(self) -> bool:
        return self.ok


StepCallback = Callable[["Skills", str], bool | None]


@dataclass(frozen=True)
class StepStatus:
    """What a step hook is told after each control step.

    Attributes:
        skill: The skill running (the phase: "pregrasp", "approach", "close", "lift", "retreat", ...).
        step: Control steps of this Skills so far.
        stopped: The step callback asked to stop (the monitor's trigger, a grasp lost in a carry).
        grasp: The grasp the running pick goes for (None outside a pick).
    """

    skill: str
    step: int
    stopped: bool
    grasp: Pose | None = None


StepHook = Callable[[Any, StepStatus], None]


def set_step_hook(env, hook: StepHook | None) -> None:
    """Every Skills on ``env`` calls ``hook(env, status)`` after each control step, after its callback (None: no
    hook). On the environment, not on one Skills: the executive and the task runner make several. A hook only
    observes: it acts on nothing, stops nothing, and reads only what the robot may (:mod:`affordkb.sim.oracle`;
    rendering a frame is allowed)."""
    env.step_hook = hook


def _rotvec(rot: np.ndarray) -> np.ndarray:
    return Rotation.from_matrix(rot).as_rotvec()


def hold_action(env) -> np.ndarray:
    """An action that holds the arm where it is (absolute pose = measured pose) with the gripper open."""
    c = arm.arm_controller(env)
    c.update(force=True)
    return np.concatenate([c.ref_pos, _rotvec(c.ref_ori_mat), [OPEN]])


class Skills:
    """Skills of one Panda in an :class:`~affordkb.sim.env.AffordEnv`.

    Args:
        env: The environment.
        callback: Called as ``callback(skills, skill_name)`` after every control step; return True to stop.
        params: Control parameters (default: the environment's).
        skill_params: The skills' speeds and tolerances (default: the environment's).
        feel: Tell "held" from the gripper's width and force, as a real hand does, instead of from the
            simulator's contacts (default: in a perceived run, see :mod:`affordkb.sim.oracle`).
    """

    def __init__(self, env, callback: StepCallback | None = None, params: ControlParams | None = None,
                 skill_params: SkillParams | None = None, feel: bool | None = None):
        self.env = env
        self.feel = getattr(env, "perceived_run", False) if feel is None else feel
        self.callback = callback
        self.p = params or env.params.control
        self.sp = skill_params or env.params.skills
        self.steps = 0
        self.grip = OPEN
        self.grasp: Pose | None = None  # the grasp the running pick goes for, for the step hook
        self._ctrl = arm.arm_controller(env)
        self._site = arm.grip_site(env)
        self._cmd = self.current_pose()
        self._v = self.p.max_linear_speed / self.p.freq
        self._w = self.p.max_angular_speed / self.p.freq

    # -- state ----------------------------------------------------------------------------------------
    def current_pose(self) -> Pose:
        """The measured grip-site pose."""
        d = self.env.sim.data
        return Pose(d.site_xpos[self._site].copy(), d.site_xmat[self._site].reshape(3, 3).copy())

    @property
    def command(self) -> Pose:
        """The pose last commanded (where the arm is going; the measured pose lags it)."""
        return self._cmd

    @property
    def control_freq(self) -> float:
        """Control steps per second of the environment."""
        return self.env.control_freq

    def holds(self, obj: str) -> bool:
        """Whether the hand holds ``obj``: both finger pads touch it (robosuite's grasp check); with ``feel``, the
        fingers were told to close and stopped apart, pressing (a hand that feels cannot tell which object it
        holds: the one it closed on)."""
        if not self.feel:
            return measure.grasp_held(self.env, obj)
        sp = self.sp
        return self.grip == CLOSE and finger_width(self.env) > sp.held_min_width and \
            finger_force(self.env) > sp.held_min_force

    def resync(self) -> None:
        """Takes the measured pose as the commanded one (after an external reset)."""
        self._cmd = self.current_pose()

    # -- one control step ------------------------------------------------------------------------------
    def _step(self, pose: Pose, skill: str) -> bool:
        """Sends one absolute command; True when the callback asks to stop."""
        action = np.empty(7)
        action[:3] = pose.pos
        action[3:6] = _rotvec(pose.rot)
        action[6] = self.grip
        self.env.step(action)
        self.steps += 1
        return self._after_step(skill)

    def _after_step(self, skill: str) -> bool:
        """The step callback, then the environment's step hook; True when the callback asks to stop."""
        stop = bool(self.callback(self, skill)) if self.callback is not None else False
        hook = getattr(self.env, "step_hook", None)
        if hook is not None:
            hook(self.env, StepStatus(skill, self.steps, stop, self.grasp))
        return stop

    def _errors(self, target: Pose) -> tuple[float, float]:
        cur = self.current_pose()
        dp = float(np.linalg.norm(cur.pos - target.pos))
        da = float(np.linalg.norm(_rotvec(target.rot @ cur.rot.T)))
        return dp, da

    # -- motion ------------------------------------------------------------------------------------------
    def move_to(self, target: Pose, *, skill: str = "move_to", speed: float = 1.0, pos_tol: float | None = None,
                hold_steps: int | None = None) -> Outcome:
        """Moves the grip site to a pose along a straight line (slerp for rotation), then holds it.

        Args:
            target: Goal pose (world frame); orientation is always commanded.
            skill: Name reported to the callback and in the outcome.
            speed: Fraction of the configured maximum speeds.
            pos_tol: Position tolerance (m); default from the parameters.
            hold_steps: Steps allowed after the path to come within tolerance.
        """
        start = self._cmd
        dp = np.linalg.norm(target.pos - start.pos)
        rel = Rotation.from_matrix(target.rot @ start.rot.T)
        da = np.linalg.norm(rel.as_rotvec())
        n = max(1, int(np.ceil(max(dp / (self._v * speed), da / (self._w * speed)))))
        rv = rel.as_rotvec()
        steps0 = self.steps
        for i in range(1, n + 1):
            s = i / n
            pose = Pose(start.pos + s * (target.pos - start.pos), Rotation.from_rotvec(s * rv).as_matrix() @ start.rot)
            self._cmd = pose
            if self._step(pose, skill):
                return Outcome(skill, Reason.ABORTED, self.steps - steps0)
        pos_tol = self.p.pos_tolerance if pos_tol is None else pos_tol
        rot_tol = np.radians(self.p.rot_tolerance_deg)
        for _ in range(self.p.settle_steps if hold_steps is None else hold_steps):
            ep, ea = self._errors(target)
            if ep <= pos_tol and ea <= rot_tol:
                return Outcome(skill, Reason.OK, self.steps - steps0, {"pos_error": ep, "rot_error": ea})
            if self._step(target, skill):
                return Outcome(skill, Reason.ABORTED, self.steps - steps0)
        ep, ea = self._errors(target)
        ok = ep <= pos_tol and ea <= rot_tol
        return Outcome(skill, Reason.OK if ok else Reason.UNREACHED, self.steps - steps0,
                       {"pos_error": ep, "rot_error": ea})

    def _gripper(self, value: float, steps: int, skill: str) -> Outcome:
        self.grip = value
        steps0 = self.steps
        for _ in range(steps):
            if self._step(self._cmd, skill):
                return Outcome(skill, Reason.ABORTED, self.steps - steps0)
        return Outcome(skill, Reason.OK, self.steps - steps0)

    def reconfigure(self, target: Pose, skill: str = "reconfigure") -> Outcome:
        """Changes the arm's configuration in joint space so that the hand is at ``target``.

        Needed before orientations the home configuration cannot rotate into under OSC (a horizontal
        hand). The OSC null-space posture is moved to the new configuration so it is kept.
        """
        q = arm.solve_ik(self.env, target.pos, target.rot)
        if q is None:
            return Outcome(skill, Reason.NO_IK)
        steps0 = self.steps
        aborted = {"flag": False}

        def on_step() -> bool:
            self.steps += 1
            stop = self._after_step(skill)
            aborted["flag"] = stop
            return stop

        arm.move_joints(self.env, q, on_step=on_step)
        self._ctrl.update_initial_joints(q)
        self._cmd = self.current_pose()
        if aborted["flag"]:
            return Outcome(skill, Reason.ABORTED, self.steps - steps0)
        # Judged in task space: OSC takes over from here and removes what is left.
        ep, ea = self._errors(target)
        k = self.sp.reconfigure_tolerance_factor
        ok = ep <= k * self.p.pos_tolerance and ea <= np.radians(k * self.p.rot_tolerance_deg)
        return Outcome(skill, Reason.OK if ok else Reason.UNREACHED, self.steps - steps0,
                       {"q": q, "pos_error": ep, "rot_error": ea})

    def pregrasp(self, grasp: Pose, standoff: float | None = None) -> Outcome:
        """Goes to the grasp pose backed off along the approach axis, gripper open."""
        self.grip = OPEN
        d = self.p.pregrasp_standoff if standoff is None else standoff
        return self.move_to(grasp.shifted(-d * grasp.approach), skill="pregrasp")

    def approach(self, grasp: Pose) -> Outcome:
        """Moves straight along the approach axis to the grasp pose (at reduced speed)."""
        return self.move_to(grasp, skill="approach", speed=self.sp.approach_speed,
                            pos_tol=self.sp.approach_pos_tolerance,
                            hold_steps=self.sp.approach_hold_factor * self.p.settle_steps)

    def close(self, obj: str | None = None) -> Outcome:
        """Closes the fingers; with ``obj`` given, succeeds only if both pads then touch it."""
        out = self._gripper(CLOSE, self.p.gripper_close_steps, "close")
        if not out.ok or obj is None:
            return out
        if not self.holds(obj):
            return Outcome("close", Reason.NO_GRASP, out.steps)
        return Outcome("close", Reason.OK, out.steps, {"grip_force": finger_force(self.env) if self.feel
                                                       else measure.grip_force(self.env, obj)})

    def release(self) -> Outcome:
        return self._gripper(OPEN, self.p.gripper_open_steps, "release")

    def _carry(self, target: Pose, obj: str | None, skill: str, speed: float | None = None) -> Outcome:
        """Moves while holding ``obj`` (at ``speed``, default the carry speed); fails with LOST_GRASP if the object
        leaves the hand."""
        speed = self.sp.carry_speed if speed is None else speed
        tracker = measure.SlipTracker(self.env, obj) if obj is not None else None
        lost = {"flag": False}
        user_cb = self.callback

        def watch(sk: Skills, name: str) -> bool | None:
            if tracker is not None:
                tracker.update()
                if not self.holds(obj):
                    lost["flag"] = True
                    return True
            return user_cb(sk, name) if user_cb is not None else None

        self.callback = watch
        try:
            out = self.move_to(target, skill=skill, speed=speed, pos_tol=self.sp.carry_pos_tolerance,
                               hold_steps=self.sp.carry_hold_steps)
        finally:
            self.callback = user_cb
        detail = dict(out.detail)
        if tracker is not None:
            detail["slip"] = tracker.result()
        if lost["flag"]:
            return Outcome(skill, Reason.LOST_GRASP, out.steps, detail)
        if out.reason is Reason.UNREACHED:
            # Payload sag under a compliant OSC leaves a small error; holding the object is what counts.
            return Outcome(skill, Reason.OK, out.steps, detail)
        return Outcome(skill, out.reason, out.steps, detail)

    def lift(self, obj: str | None = None, height: float | None = None) -> Outcome:
        """Lifts straight up by ``height`` (default from the parameters), checking the grasp holds."""
        h = self.p.lift_height if height is None else height
        return self._carry(self._cmd.shifted((0, 0, h)), obj, "lift")

    def transport(self, target: Pose, obj: str | None = None, *, skill: str = "transport",
                  speed: float | None = None) -> Outcome:
        """Carries the held object to a gripper pose (at ``speed``, a fraction of the maximum speeds; default the
        carry speed), failing with LOST_GRASP if it leaves the hand; ``skill`` is the name reported to the
        callback."""
        return self._carry(target, obj, skill, speed=speed)

    def place(self, target: Pose, obj: str | None = None, above: float | None = None) -> Outcome:
        """Carries over the target gripper pose at the current height, down to ``above`` it (default from the
        parameters), lowers onto it and lets go. Going over first and then down keeps the object off the rims
        and walls a straight diagonal path would cut through."""
        above = self.sp.place_above if above is None else above
        over = target.shifted((0, 0, max(above, float(self.current_pose().pos[2] - target.pos[2]))))
        out = self._carry(over, obj, "place")
        if out.ok:
            down1 = self._carry(target.shifted((0, 0, above)), obj, "place", speed=self.sp.place_lower_speed)
            out = Outcome("place", down1.reason, out.steps + down1.steps, down1.detail)
        if not out.ok:
            return out
        down = self._set_down(target, "place")
        rel = self.release()
        return Outcome("place", Reason.OK if rel.ok else rel.reason, out.steps + down.steps + rel.steps, out.detail)

    def _set_down(self, target: Pose, skill: str) -> Outcome:
        """The last, slow move onto where the held object is let go."""
        sp = self.sp
        return self.move_to(target, skill=skill, speed=sp.set_down_speed, pos_tol=sp.set_down_pos_tolerance,
                            hold_steps=sp.set_down_hold_steps)

    def hand_for_object(self, obj: str, pos, yaw: float | None = None) -> Pose:
        """The hand pose that puts the held object's origin (its bottom centre) at ``pos``.

        Uses the hand-object transform as it is now, so what the grasp did to the object is kept;
        ``yaw`` turns the object about the vertical (default: as it is).
        """
        hand = self.current_pose()
        t_hand = np.eye(4)
        t_hand[:3, :3], t_hand[:3, 3] = hand.rot, hand.pos
        with outside("scripted placement: the held object in the hand"):
            t_obj = self.env.object_pose_matrix(obj)
        rel = np.linalg.inv(t_hand) @ t_obj  # object in the hand frame
        if yaw is not None:
            cur = np.arctan2(t_obj[1, 0], t_obj[0, 0])
            t_obj[:3, :3] = Rotation.from_euler("z", yaw - cur).as_matrix() @ t_obj[:3, :3]
        t_obj[:3, 3] = pos
        t_new = t_obj @ np.linalg.inv(rel)
        return Pose(t_new[:3, 3], t_new[:3, :3])

    def place_object(self, obj: str, pos, yaw: float | None = None, clearance: float | None = None) -> Outcome:
        """Carries the held object over ``pos`` (world position for its bottom centre), lowers it there
        with ``clearance`` to spare, and lets go. Use it to put an object on a support or into a container."""
        c = self.p.place_clearance if clearance is None else clearance
        target = self.hand_for_object(obj, np.asarray(pos, dtype=float) + [0.0, 0.0, c], yaw)
        return self.place(target, obj)

    def put_in(self, obj: str, host: str, region: str | None = None, clearance: float | None = None) -> Outcome:
        """Puts the held object into a container's or fixture's region, at its freest spot (:meth:`free_spot`)."""
        model = self.env.objects[host].model
        if not model.regions:
            raise ValueError(f"{host} ({model.category}) has no region to put things in")
        reg = model.region(region) if region else model.regions[0]
        return self.place_object(obj, self.free_spot(obj, host, reg), clearance=clearance)

    @outside("scripted placement: a free spot in the host")
    def free_spot(self, obj: str, host: str, reg) -> np.ndarray:
        """Where in a host's region to set an object down: of a grid of spots where its footprint fits, the
        one farthest from what else stands over the region (a basket's handle arching over the middle,
        objects put in before). World position on the region's floor."""
        from affordkb.objects.facts import object_facts

        env = self.env
        t = env.body_pose_matrix(host, reg.body)
        facts = object_facts(env.objects[obj].model)
        half = (np.asarray(facts.bbox_hi[:2]) - np.asarray(facts.bbox_lo[:2])).max() / 2
        lo, hi = np.asarray(reg.lo[:2], float), np.asarray(reg.hi[:2], float)
        lo_fit, hi_fit = np.minimum(lo + half, (lo + hi) / 2), np.maximum(hi - half, (lo + hi) / 2)
        grid = self.sp.free_spot_grid
        gx, gy = np.meshgrid(np.linspace(lo_fit[0], hi_fit[0], grid), np.linspace(lo_fit[1], hi_fit[1], grid))
        spots = np.column_stack([gx.ravel(), gy.ravel()])
        inv = np.linalg.inv(t)
        oracle_read(env, "free_spot: the host's geoms")
        m, d = env.sim.model, env.sim.data
        others = [n for n in env.objects if n not in (obj, host) and env.objects[n].model.movable]
        points = [d.geom_xpos[m.geom_name2id(g)] for part in env.objects[host].model.parts if part.name != "body"
                  for g in env.objects[host].part_geoms(part.name)]
        points += [env.object_pose(n)[0] for n in others]
        local = [(inv[:3, :3] @ p + inv[:3, 3]) for p in points]
        # Only what stands above the floor inside the region's outline matters.
        near = [q[:2] for q in local
                if np.all(q[:2] >= lo - half) and np.all(q[:2] <= hi + half) and q[2] > reg.lo[2]]
        if near:
            clearance = np.min(np.linalg.norm(spots[:, None, :] - np.asarray(near)[None], axis=2), axis=1)
            best = spots[int(np.argmax(clearance))]
        else:
            best = (lo + hi) / 2
        return t[:3, :3] @ np.array([best[0], best[1], reg.lo[2]]) + t[:3, 3]

    def insert(self, obj: str, host: str, region: str | None = None, clearance: float | None = None) -> Outcome:
        """Slides the held object into a closed region (a microwave's inside) through its open front.

        A region under a shell cannot be entered from above: the hand and wrist would hit the roof. The
        object is carried at its current height to above a point ``insert_standoff`` in front of the
        opening (the host's -x face, toward the robot), lowered there to ``insert_height`` over the
        region's floor, pushed in horizontally, set down and let go; the hand backs out the way it came.
        With a hinged door the way in is on the side away from the hinge, where the open door is not.
        """
        model = self.env.objects[host].model
        if not model.regions:
            raise ValueError(f"{host} ({model.category}) has no region to put things in")
        reg = model.region(region) if region else model.regions[0]
        c = self.p.place_clearance if clearance is None else clearance
        with outside("scripted placement: the host's region"):
            t = self.env.body_pose_matrix(host, reg.body)
        centre = np.array([(reg.lo[0] + reg.hi[0]) / 2, (reg.lo[1] + reg.hi[1]) / 2, reg.lo[2]])
        # An open door stands out in front of the hinge side of the opening: go in on the other side.
        hinge = next((b for b in model.bodies if b.joint is not None and b.joint.kind == "hinge"), None)
        if hinge is not None and abs(hinge.pos[1]) > 1e-6:
            centre[1] -= np.sign(hinge.pos[1]) * (reg.hi[1] - reg.lo[1]) / 4
        floor = t[:3, :3] @ centre + t[:3, 3]
        inside = self.hand_for_object(obj, floor + [0.0, 0.0, c + self.p.insert_height])
        return self.slide_in(obj, inside, -t[:3, 0], centre[0] - reg.lo[0])

    def slide_in(self, obj: str | None, inside: Pose, out_dir, depth: float) -> Outcome:
        """Carries the held object to the hand pose ``inside`` through an opening ``depth`` m from there along
        ``out_dir`` (horizontal, out of the opening): at the current height to above a point ``insert_standoff``
        outside the opening, down to it, in, then set down ``insert_height`` lower and let go; the hand backs out
        the way it came."""
        entry = inside.shifted(np.asarray(out_dir, dtype=float) * (depth + self.p.insert_standoff))
        above = entry.shifted((0.0, 0.0, max(0.0, self.current_pose().pos[2] - entry.pos[2])))
        steps0 = self.steps
        for target, speed in zip((above, entry, inside), self.sp.insert_speeds):
            out = self._carry(target, obj, "insert", speed=speed)
            if not out.ok:
                return Outcome("insert", out.reason, self.steps - steps0, out.detail)
        self._set_down(inside.shifted((0.0, 0.0, -self.p.insert_height)), "insert")
        rel = self.release()
        self.move_to(Pose(entry.pos, self._cmd.rot), skill="insert", pos_tol=self.sp.retreat_pos_tolerance)
        return Outcome("insert", Reason.OK if rel.ok else rel.reason, self.steps - steps0, out.detail)

    def retreat(self, distance: float | None = None) -> Outcome:
        """Backs off along the approach axis."""
        d = self.p.retreat_distance if distance is None else distance
        return self.move_to(self._cmd.shifted(-d * self._cmd.approach), skill="retreat",
                            pos_tol=self.sp.retreat_pos_tolerance)

    # -- composites ---------------------------------------------------------------------------------------
    def nearest(self, grasp: Pose) -> Pose:
        """The grasp or its 180-degree twin, whichever needs less wrist rotation from the current command.

        For a hand pointing down, a turn about the vertical is mostly joint 7's: a twin that would
        drive joint 7 past its limit is not taken.
        """
        alt = flipped(grasp)
        angle = lambda p: np.linalg.norm(_rotvec(p.rot @ self._cmd.rot.T))  # noqa: E731
        order = sorted((grasp, alt), key=angle)
        down = self.sp.down_approach_z
        if grasp.approach[2] < down and self._cmd.approach[2] < down:
            m, d = self.env.sim.model, self.env.sim.data
            j7 = self.env.robots[0]._ref_arm_joint_indexes[-1]
            q7 = d.qpos[self.env.robots[0]._ref_arm_joint_pos_indexes[-1]]
            margin = self.sp.joint7_margin
            lo, hi = m.jnt_range[j7] + np.array([margin, -margin])
            for cand in order:
                # Signed turn about the world vertical; the hand's z points down, so joint 7 turns the other way.
                turn = _rotvec(cand.rot @ self._cmd.rot.T)[2]
                if lo <= q7 - turn <= hi:
                    return cand
        return order[0]

    def pick(self, obj: str, grasp: Pose, lift_height: float | None = None, plan_arm: bool | None = None) -> Outcome:
        """[reconfigure] -> pregrasp -> approach -> close -> lift; the first failure's outcome is returned.

        Args:
            obj: The object to pick.
            grasp: Grip-site pose at the grasp; used as given or turned 180 degrees about its approach,
                whichever is nearer.
            lift_height: Lift distance (default from the parameters).
            plan_arm: Move the arm by IK to the pre-grasp configuration first. Default: when the approach
                is more than ``plan_arm_tilt_deg`` (45 degrees) from straight down (the home configuration
                cannot rotate there).
        """
        self.grasp = grasp = self.nearest(grasp)
        try:
            return self._pick(obj, grasp, lift_height, plan_arm)
        finally:
            self.grasp = None

    def _pick(self, obj: str, grasp: Pose, lift_height: float | None, plan_arm: bool | None) -> Outcome:
        if plan_arm is None:
            tilt = np.radians(self.sp.plan_arm_tilt_deg)
            plan_arm = float(grasp.approach @ np.array([0.0, 0.0, -1.0])) < np.cos(tilt)
        standoff = self.p.pregrasp_standoff
        steps0 = self.steps
        if plan_arm:
            out = self.reconfigure(grasp.shifted(-standoff * grasp.approach))
            # An inexact joint move is fine: the pre-grasp under OSC judges the pose.
            if out.reason in (Reason.NO_IK, Reason.ABORTED):
                return Outcome("pick", out.reason, self.steps - steps0, {"failed": out.skill})
        for step in (lambda: self.pregrasp(grasp), lambda: self.approach(grasp), lambda: self.close(obj),
                     lambda: self.lift(obj, lift_height)):
            out = step()
            if not out.ok:
                return Outcome("pick", out.reason, self.steps - steps0, {"failed": out.skill, **out.detail})
        return Outcome("pick", Reason.OK, self.steps - steps0, out.detail)

    def handle_grasp(self, fixture: str, body: str) -> Pose:
        """A top-down grasp of a fixture's handle bar (the handle part's first primitive).

        The fingers close along the front's normal, so pulling and pushing press on the bar instead of
        relying on friction: a vertical bar (door) is taken at its free upper end, a horizontal bar
        (drawer) at its middle.
        """
        env = self.env
        obj = env.objects[fixture]
        gid = env.sim.model.geom_name2id(obj.part_geoms("handle")[0])
        oracle_read(env, "the fixture handle's geom")
        centre = env.sim.data.geom_xpos[gid].copy()
        half_z = obj.model.part("handle").primitives[0].size[2]
        t_body = env.body_pose_matrix(fixture, body)
        if obj.model.body(body).joint.kind == "hinge":
            grip_depth = min(self.sp.handle_grip_depth, half_z)
            return grasp_pose(centre + np.array([0, 0, half_z - grip_depth]), (0, 0, -1), t_body[:3, 0])
        return grasp_pose(centre, (0, 0, -1), t_body[:3, 0])

    def _move_joint(self, fixture: str, body: str, target_q: float, skill: str) -> Outcome:
        """Grasps the handle of one of our fixtures and drags it along the joint's path to ``target_q``."""
        env = self.env
        joint = env.objects[fixture].model.body(body).joint
        t_body = env.body_pose_matrix(fixture, body)
        pivot = t_body[:3, 3] + t_body[:3, :3] @ np.asarray(joint.pos)
        return self.drag_joint(self.nearest(self.handle_grasp(fixture, body)), pivot,
                               t_body[:3, :3] @ np.asarray(joint.axis), joint.kind == "hinge",
                               lambda: env.joint_position(fixture, body), target_q, skill)

    def drag_joint(self, grasp: Pose, pivot, axis, hinge: bool, joint_q: Callable[[], float], target_q: float,
                   skill: str, *, plan_arm: bool = False, retreat=None, push: bool = False,
                   above: float = 0.0, past: float = 0.0) -> Outcome:
        """Grasps a handle at ``grasp``, drags it along a joint's path to ``target_q``, lets go and backs off.

        The path turns about ``axis`` through ``pivot`` (a hinge: a door, a knob) or slides along ``axis`` (a
        drawer); ``joint_q`` reads the joint, whose coordinate grows along the axis. ``plan_arm`` first moves the
        arm by IK to the pre-grasp (a hand that is not pointing down); ``retreat`` is the way the hand backs off
        once done (default: straight up). ``push``: the closed hand comes to ``grasp`` (its finger tips against the
        part) and pushes instead of holding. ``above``: the hand first comes down to the pre-grasp from that high
        over it (to pass over the fixture instead of through it). ``past``: the hand's path goes that much beyond
        ``target_q`` (a push keeps pressing through the arm's lag; a joint stops at its limit).
        """
        steps0 = self.steps
        standoff = self.sp.handle_pregrasp_standoff
        pre = grasp.shifted(-standoff * grasp.approach)
        if push:
            steps = [lambda: self.pregrasp(grasp, standoff),
                     lambda: self._gripper(CLOSE, self.p.gripper_close_steps, skill), lambda: self.approach(grasp)]
        else:
            steps = [lambda: self.pregrasp(grasp, standoff), lambda: self.approach(grasp), lambda: self.close()]
        if above:
            steps.insert(0, lambda: self.move_to(pre.shifted((0, 0, above)), skill=skill,
                                                 pos_tol=self.sp.retreat_pos_tolerance))
        if plan_arm:
            steps.insert(0, lambda: self.reconfigure(pre.shifted((0, 0, above))))
        for step in steps:
            out = step()
            if not out.ok and not (out.skill == "reconfigure" and out.reason is Reason.UNREACHED):
                return Outcome(skill, out.reason, self.steps - steps0, {"failed": out.skill})
        q0 = joint_q()
        pivot, axis = np.asarray(pivot, dtype=float), np.asarray(axis, dtype=float)
        # Slower than in free space: the hand drags a fixture through a compliant grasp.
        end = target_q + np.sign(target_q - q0) * past
        n = max(1, int(np.ceil(abs(end - q0) / (self.sp.drag_speed * (self._w if hinge else self._v)))))
        for i in range(1, n + 1):
            dq = (end - q0) * i / n
            if hinge:
                r = Rotation.from_rotvec(axis * dq).as_matrix()
                pose = Pose(pivot + r @ (grasp.pos - pivot), r @ grasp.rot)
            else:
                pose = grasp.shifted(axis * dq)
            self._cmd = pose
            if self._step(pose, skill):
                return Outcome(skill, Reason.ABORTED, self.steps - steps0)
        # Hold the end pose until the joint gets there: the compliant arm lags the path.
        settled = self.sp.hinge_settle_tolerance if hinge else self.sp.slide_settle_tolerance
        for _ in range(self.p.settle_steps):
            if abs(joint_q() - target_q) < settled:
                break
            if self._step(self._cmd, skill):
                return Outcome(skill, Reason.ABORTED, self.steps - steps0)
        if not push:
            self.release()
        away = (0, 0, self.sp.fixture_retreat_height) if retreat is None else retreat
        self.move_to(self._cmd.shifted(away), skill="retreat", pos_tol=self.sp.retreat_pos_tolerance)
        q = joint_q()
        reached_tol = self.sp.hinge_reached_tolerance if hinge else self.sp.slide_reached_tolerance
        reached = abs(q - target_q) <= reached_tol
        return Outcome(skill, Reason.OK if reached else Reason.NOT_MOVED, self.steps - steps0, {"q": q, "q0": q0})

    def open_door(self, fixture: str, angle: float | None = None) -> Outcome:
        """Opens a hinged door (body "door") to ``angle`` rad (default from the parameters) by pulling its handle
        along the arc."""
        angle = self.sp.door_open_angle if angle is None else angle
        return self._move_joint(fixture, "door", angle, "open_door")

    def close_door(self, fixture: str, push_at: float | None = None) -> Outcome:
        """Closes a hinged door by pushing its outer face with the closed hand.

        Pushing at ``push_at`` of the door's width from the hinge (default from the parameters) keeps the hand
        farther from the robot's base than the handle would, where a folded arm tracks the arc poorly.
        """
        sp = self.sp
        push_at = sp.door_push_at if push_at is None else push_at
        env = self.env
        skill = "close_door"
        model = env.objects[fixture].model
        joint = model.body("door").joint
        panel = model.part("door").primitives[0]
        width, half_t, half_h = 2 * panel.size[1], panel.size[0], panel.size[2]
        steps0 = self.steps
        t_body = env.body_pose_matrix(fixture, "door")
        pivot = t_body[:3, 3] + t_body[:3, :3] @ np.asarray(joint.pos)
        axis = t_body[:3, :3] @ np.asarray(joint.axis)
        q0 = env.joint_position(fixture, "door")
        # Contact point on the outer face (door frame: -x out, +y away from the hinge), the finger pads under
        # the top edge: the hand's body, about that far above the pads, stays over the door.
        local = np.array([panel.pos[0] - half_t, push_at * width, panel.pos[2] + half_h - sp.door_pad_below_top])

        def hand_at(q: float, back: float) -> Pose:
            r = Rotation.from_rotvec(axis * (q - q0)).as_matrix()
            normal = r @ -t_body[:3, 0]
            point = pivot + r @ (t_body[:3, :3] @ local + t_body[:3, 3] - pivot)
            return grasp_pose(point + normal * (sp.finger_clear + back), (0, 0, -1), r @ t_body[:3, 1])

        self.grip = CLOSE
        start = self.nearest(hand_at(q0, sp.door_standoff))
        flip = not np.allclose(start.rot, hand_at(q0, sp.door_standoff).rot)
        above = start.shifted((0, 0, sp.door_above))
        for out in (self.move_to(above, skill=skill, pos_tol=sp.door_above_pos_tolerance),
                    self.move_to(start, skill=skill, pos_tol=sp.door_reach_pos_tolerance)):
            if not out.ok:
                return Outcome(skill, out.reason, self.steps - steps0, {"failed": "reach door"})
        n = max(1, int(np.ceil(abs(q0) / (sp.drag_speed * self._w))))
        for i in range(1, n + 1):
            # Aim a little past the face so the push keeps contact through the arm's lag.
            pose = hand_at(q0 * (1 - i / n), -sp.door_push_past)
            pose = flipped(pose) if flip else pose
            self._cmd = pose
            if self._step(pose, skill):
                return Outcome(skill, Reason.ABORTED, self.steps - steps0)
        for _ in range(self.p.settle_steps):
            if abs(env.joint_position(fixture, "door")) < joint.closed_below * sp.door_closed_fraction:
                break
            if self._step(self._cmd, skill):
                return Outcome(skill, Reason.ABORTED, self.steps - steps0)
        back = self._cmd.shifted(-(t_body[:3, 0]) * -sp.door_back_out)  # straight back out, away from the face
        self.move_to(back.shifted((0, 0, sp.door_rise)), skill="retreat", pos_tol=sp.retreat_pos_tolerance)
        self.grip = OPEN
        q = env.joint_position(fixture, "door")
        ok = abs(q) <= joint.closed_below
        return Outcome(skill, Reason.OK if ok else Reason.NOT_MOVED, self.steps - steps0, {"q": q, "q0": q0})

    def open_drawer(self, fixture: str, distance: float | None = None) -> Outcome:
        """Pulls a drawer (body "drawer") out by ``distance`` m (default from the parameters)."""
        distance = self.sp.drawer_open_distance if distance is None else distance
        return self._move_joint(fixture, "drawer", distance, "open_drawer")

    def close_drawer(self, fixture: str) -> Outcome:
        return self._move_joint(fixture, "drawer", 0.0, "close_drawer")
