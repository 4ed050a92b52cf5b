"""Simulation speed: our skills layer vs robosuite's env.step, raw MuJoCo, offscreen rendering.

Run:  MUJOCO_GL=egl python bench/sim_speed.py [--steps 400] [--seed 0]

The skills layer is timed on a pick-and-lift loop in a cluttered scene; the very same actions are
then replayed through ``env.step`` from the same initial state, so the ratio is the cost our layer
adds per control step (target: within 10 %). The two alternate round by round and each round's ratio is taken
on its own pair, so a machine whose speed drifts moves both halves of a pair alike: the median of the rounds'
ratios is the figure, their spread how far to trust it.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from affordkb.sim.camera import Cameras  # noqa: E402
from affordkb.sim.env import make_env  # noqa: E402
from affordkb.sim.scene import clutter_scene  # noqa: E402
from affordkb.sim.skills import Skills, top_down  # noqa: E402


def _skills_loop(env, steps: int, record: list) -> float:
    """Repeats pick / lift / put-down of the target until ``steps`` control steps have run."""
    original = env.step

    def recording_step(action):
        record.append(np.array(action, copy=True))
        return original(action)

    env.step = recording_step
    sk = Skills(env)
    target = env.layout.target
    t0 = time.perf_counter()
    while sk.steps < steps:
        pos, quat = env.object_pose(target)
        yaw = 2 * np.arctan2(quat[3], quat[0])
        height = env.objects[target].model.facts.dimensions[2]
        grasp = top_down(pos + [0, 0, height - 0.02], yaw)
        sk.pick(target, grasp, lift_height=0.1)
        sk.move_to(grasp.shifted((0, 0, 0.01)), pos_tol=0.02)
        sk.release()
        sk.retreat(0.08)
    elapsed = time.perf_counter() - t0
    env.step = original
    return elapsed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=400, help="control steps to time (20 Hz)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=60, help="frames per render figure")
    ap.add_argument("--rounds", type=int, default=7, help="alternating timing rounds (median and spread reported)")
    args = ap.parse_args(argv)

    layout = clutter_scene("Box", seed=args.seed)
    env = make_env(layout)
    env.settle(5)
    state = env.sim.get_state()

    def restore():
        env.sim.set_state(state)
        env.sim.forward()
        env.robots[0].composite_controller.reset()

    # Alternate the two loops from the same state so neither gets a warmer cache; report medians.
    skills_times, env_times = [], []
    actions: list[np.ndarray] = []
    for _ in range(args.rounds):
        restore()
        actions = []
        skills_times.append(_skills_loop(env, args.steps, actions))
        restore()
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        env_times.append(time.perf_counter() - t0)
    n = len(actions)
    t_skills, t_env = float(np.median(skills_times)), float(np.median(env_times))
    ratios = np.array(skills_times) / np.array(env_times) - 1.0

    model, data = env.sim.model._model, env.sim.data._data
    raw_steps = 5000
    t0 = time.perf_counter()
    for _ in range(raw_steps):
        mujoco.mj_step(model, data)
    t_raw = time.perf_counter() - t0

    renders = {}
    for fast in (False, True):
        cams = Cameras(env, 256, 256, fast=fast)
        cams.render("agentview")  # warm up the context
        for label, kw in (("rgb", dict(depth=False, segmentation=False)),
                          ("rgb+depth", dict(depth=True, segmentation=False)),
                          ("segmentation", dict(rgb=False, depth=False, segmentation=True))):
            t0 = time.perf_counter()
            for _ in range(args.frames):
                cams.render("agentview", **kw)
            renders[(label, fast)] = args.frames / (time.perf_counter() - t0)

    skills_rate, env_rate = n / t_skills, n / t_env
    substeps = int(round(env.control_timestep / env.model_timestep))
    print(f"command: MUJOCO_GL={os.environ['MUJOCO_GL']} python bench/sim_speed.py --steps {args.steps} "
          f"--seed {args.seed} --rounds {args.rounds}")
    print(f"scene: clutter around a box, {len(layout.models)} objects, Panda OSC_POSE absolute, "
          f"{env.control_freq} Hz control, {substeps} physics steps of {env.model_timestep * 1000:.0f} ms each")
    realtime = n / env.control_freq / t_skills
    print(f"skills layer      {skills_rate:8.1f} control steps/s  ({n} steps, {realtime:.1f}x real time)")
    print(f"robosuite env.step{env_rate:8.1f} control steps/s  (same actions replayed)")
    print(f"overhead of skills layer: {np.median(ratios) * 100:+.1f} %  (median of {args.rounds} alternating rounds' "
          f"paired ratios, spread {ratios.min() * 100:+.1f} to {ratios.max() * 100:+.1f} %; target within +10 %)")
    raw = raw_steps / t_raw
    print(f"raw mujoco mj_step{raw:8.0f} physics steps/s  ({raw / substeps:.0f} control-step equivalents/s)")
    for (label, fast), fps in renders.items():
        print(f"render 256x256 {label:13s} {'fast' if fast else 'full':4s} {fps:7.1f} frames/s")
    print("(full: shadows and reflections on; fast: off. Depth here is one pass returning RGB and depth.)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
