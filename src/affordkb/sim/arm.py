"""Arm configurations: inverse kinematics for a grip-site pose and joint-space moves (experimental).

Some orientations (a horizontal hand, e.g. for a mug handle) cannot be reached by rotating from the
home pose under OSC: joint 6 runs into its limit. The arm must change configuration first: solve IK
for the pose, then move there in joint space. The joint move uses its own joint impedance with
gravity and Coriolis compensation (robosuite's controller stays OSC_POSE). No collision-free path
is planned: the move is a straight line in joint space, so make it away from obstacles. Tilted hands
(up to ~60 degrees from vertical) come out well; a horizontal hand ends within a few degrees and
OSC takes it the rest of the way.
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

LIMIT_MARGIN = 0.05  # rad kept from every joint limit
ROT_WEIGHT = 0.2  # m per rad: weighs orientation against position error in the IK residual


def arm_controller(env):  # noqa: ANN001, ANN201 - robosuite's env and its arm controller
    """The arm's controller (robosuite's "right" part of the Panda's composite controller)."""
    return env.robots[0].composite_controller.part_controllers["right"]


def grip_site(env) -> int:  # noqa: ANN001 - robosuite's env
    """The id of the grip site, the point the arm controller and the IK place: the robot's own end effector."""
    return env.sim.model.site_name2id(arm_controller(env).ref_name)


def _arm(env):
    robot = env.robots[0]
    return (np.array(robot._ref_arm_joint_pos_indexes), np.array(robot._ref_arm_joint_vel_indexes),
            np.array(robot._ref_arm_joint_actuator_indexes), np.array(robot._ref_arm_joint_indexes))


def _link_bodies(env) -> np.ndarray:
    m = env.sim.model
    names = [n for n in env.robots[0].robot_model.bodies if n.endswith(("link3", "link4", "link5", "link6", "link7"))]
    names += [n for n in env.robots[0].gripper["right"].bodies]
    return np.array([m.body_name2id(n) for n in names], dtype=int)


def solve_ik(env, pos, rot, *, seeds: int = 24, tol_pos: float = 5e-4, tol_rot: float = 5e-3,
             iters: int = 100, clearance: float = 0.03) -> np.ndarray | None:
    """Joint positions that put the grip site at (pos, rot), or None.

    Bounded least squares (joint limits as bounds) from several seeds (the current configuration, the
    home one, wrist-turned and elbow variants, seeded draws round home). Answers that put an arm link or
    the hand within
    ``clearance`` of the table top are dropped; of the rest, the one nearest the current configuration
    with the most room to the joint limits wins.
    """
    m = env.sim.model._model
    qidx, vidx, _, jidx = _arm(env)
    site = grip_site(env)
    lo = m.jnt_range[jidx, 0] + LIMIT_MARGIN
    hi = m.jnt_range[jidx, 1] - LIMIT_MARGIN
    scratch = mujoco.MjData(m)
    scratch.qpos[:] = env.sim.data.qpos
    q_now = env.sim.data.qpos[qidx].copy()
    home = np.asarray(env.robots[0].init_qpos, dtype=float)
    starts = [q_now, home]
    for q5 in (np.pi / 2, -np.pi / 2):
        s = home.copy()
        s[4] = q5
        starts.append(s)
    # Elbow and wrist pitch variants: a horizontal hand needs a less bent elbow so that joint 6 can
    # pitch the hand up without reaching its limit.
    for q2 in (-0.3, 0.2, 0.7):
        for q4 in (-2.3, -1.8, -1.3):
            for q6 in (1.6, 2.6, 3.4):
                starts.append(np.array([0.0, q2, 0.0, q4, 0.0, q6, home[6]]))
    rng = np.random.default_rng(0)  # fixed: the same pose gives the same configuration
    starts += [home + rng.normal(0.0, 0.8, size=home.shape) for _ in range(seeds)]
    links = _link_bodies(env)
    table_z = env.params.table.top_z
    jp = np.zeros((3, m.nv))
    jr = np.zeros((3, m.nv))

    def residual(q):
        scratch.qpos[qidx] = q
        mujoco.mj_kinematics(m, scratch)
        ep = pos - scratch.site_xpos[site]
        er = Rotation.from_matrix(rot @ scratch.site_xmat[site].reshape(3, 3).T).as_rotvec()
        return np.concatenate([ep, ROT_WEIGHT * er])

    def jacobian(q):
        scratch.qpos[qidx] = q
        mujoco.mj_kinematics(m, scratch)
        mujoco.mj_comPos(m, scratch)
        mujoco.mj_jacSite(m, scratch, jp, jr, site)
        # d(residual)/dq = -J (small-angle approximation for the rotation part)
        return -np.vstack([jp[:, vidx], ROT_WEIGHT * jr[:, vidx]])

    best, best_score = None, np.inf
    for q in starts:
        sol = least_squares(residual, np.clip(q, lo + 1e-6, hi - 1e-6), jac=jacobian, bounds=(lo, hi),
                            method="trf", max_nfev=iters, xtol=1e-10, ftol=1e-12)
        r = residual(sol.x)
        if np.linalg.norm(r[:3]) > tol_pos or np.linalg.norm(r[3:]) / ROT_WEIGHT > tol_rot:
            continue
        if scratch.xpos[links, 2].min() < table_z + clearance:
            continue
        q = sol.x
        margin = np.min(np.minimum(q - lo, hi - q))
        score = np.linalg.norm(q - q_now) - 2.0 * min(margin, 0.5)
        if score < best_score:
            best, best_score = q.copy(), score
    return best


def move_joints(env, q_target, *, max_speed: float = 1.0, hold_steps: int = 10, kp: float = 150.0,
                on_step=None) -> bool:
    """Moves the arm to ``q_target`` along a smooth joint-space path, one control step at a time.

    The fingers keep their last command. ``on_step()`` runs after every control step; if it returns
    True the move stops. Returns True when the target is reached within 0.02 rad.
    """
    sim = env.sim
    m, d = sim.model._model, sim.data._data
    qidx, vidx, aidx, _ = _arm(env)
    kd = 2.0 * np.sqrt(kp)
    lo, hi = m.actuator_ctrlrange[aidx, 0], m.actuator_ctrlrange[aidx, 1]
    q0 = d.qpos[qidx].copy()
    q_target = np.asarray(q_target, dtype=float)
    substeps = int(round(env.control_timestep / env.model_timestep))
    n = max(1, int(np.ceil(np.max(np.abs(q_target - q0)) / (max_speed * env.control_timestep))))
    full = np.zeros((m.nv, m.nv))
    for i in range(1, n + hold_steps + 1):
        s = min(1.0, i / n)
        s = s * s * (3 - 2 * s)  # smoothstep: zero velocity at both ends
        q_des = q0 + s * (q_target - q0)
        for _ in range(substeps):
            mujoco.mj_fullM(m, full, d.qM)
            # Diagonal inertia only: with the full matrix, a saturated wrist motor lets the coupling
            # terms push the other joints the wrong way on long moves.
            mass = full[vidx, vidx]
            err = q_des - d.qpos[qidx]
            tau = mass * (kp * err - kd * d.qvel[vidx]) + d.qfrc_bias[vidx]
            d.ctrl[aidx] = np.clip(tau, lo, hi)
            mujoco.mj_step(m, d)
        env.cur_time += env.control_timestep
        if on_step is not None and on_step():
            return False
    return bool(np.max(np.abs(d.qpos[qidx] - q_target)) < 0.02)
