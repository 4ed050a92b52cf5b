"""Task-run throughput and where an episode's time goes: KB and rules against physics, rendering, planning.

Run:  MUJOCO_GL=egl python bench/task_runs.py [--tasks T ...] [--trials 2] [--method full]

One worker (this process) runs the trials as `affordkb run` does. Time is attributed exclusively to the
innermost of these calls (a store commit inside a perception write counts as KB, not perception):
  kb        Store.commit (validation, rdflib, the Prolog mirror) and every PrologEngine query or call
  physics   robosuite's env.step (controller and MuJoCo substeps)
  render    offscreen camera renders
  percept   scene-graph building from a frame
  planning  grasp sampling, scoring and FCL checks (GraspPlanner.plan outside its KB calls)
  other     the rest (skills, IK, monitor geometry, scene building, env creation)
Targets (issue 6): KB and rules under 5 ms per control step and under 10 % of an episode.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections import defaultdict

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

from affordkb.grasp.planner import GraspPlanner  # noqa: E402
from affordkb.kb.engine import PrologEngine  # noqa: E402
from affordkb.kb.store import Store  # noqa: E402
from affordkb.perception.scene_graph import SceneGraphBuilder  # noqa: E402
from affordkb.sim.camera import Cameras  # noqa: E402
from affordkb.sim.env import AffordEnv  # noqa: E402
from affordkb.tasks.executor import WorkerContext, run_trial  # noqa: E402
from affordkb.tasks.runner import Trial, trial_seed  # noqa: E402

CATEGORIES = ("kb", "physics", "render", "percept", "planning")


class Attribution:
    """Exclusive time per category: a call's time minus the time of the wrapped calls inside it."""

    def __init__(self) -> None:
        self.total: dict[str, float] = defaultdict(float)
        self.stack: list[list] = []  # [category, start, time in children]

    def wrap(self, owner, name: str, category: str) -> None:
        original = getattr(owner, name)
        attr = self

        def timed(*args, **kwargs):
            attr.stack.append([category, time.perf_counter(), 0.0])
            try:
                return original(*args, **kwargs)
            finally:
                cat, t0, inner = attr.stack.pop()
                spent = time.perf_counter() - t0
                attr.total[cat] += spent - inner
                if attr.stack:
                    attr.stack[-1][2] += spent

        setattr(owner, name, timed)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", nargs="+", default=["put_mug_in_microwave", "cut_avoid_blade_grasp",
                                                    "pick_from_clutter"])
    ap.add_argument("--trials", type=int, default=2)
    ap.add_argument("--method", default="full")
    args = ap.parse_args()

    attr = Attribution()
    for owner, name, cat in ((Store, "commit", "kb"), (PrologEngine, "query", "kb"),
                             (PrologEngine, "call_json", "kb"), (AffordEnv, "step", "physics"),
                             (Cameras, "render", "render"), (SceneGraphBuilder, "build", "percept"),
                             (GraspPlanner, "plan", "planning")):
        attr.wrap(owner, name, cat)
    ctx = WorkerContext()
    # A first trial outside the figures: imports, model loading and first-call compilation.
    run_trial(Trial(args.tasks[0], args.method, 99, 99), ctx)
    attr.total.clear()

    rows, t0 = [], time.perf_counter()
    for task in args.tasks:
        for i in range(args.trials):
            rows.append(run_trial(Trial(task, args.method, i, trial_seed(0, task, i)), ctx))
            r = rows[-1]
            print(f"  {task} #{i}: {'ok' if r['success'] else 'fail'} in {r['seconds']:.1f} s, "
                  f"{r.get('steps', 0)} control steps", file=sys.stderr)
    wall = time.perf_counter() - t0
    steps = sum(r.get("steps", 0) for r in rows)
    monitor_kb = sum(r.get("kb_seconds", 0.0) for r in rows)
    shares = {c: attr.total.get(c, 0.0) for c in CATEGORIES}
    shares["other"] = wall - sum(shares.values())

    print(f"bench/task_runs.py --tasks {' '.join(args.tasks)} --trials {args.trials} --method {args.method}")
    print(f"episodes: {len(rows)} in {wall:.1f} s -> {60 * len(rows) / wall:.2f} episodes/min per worker "
          f"({sum(r['success'] for r in rows)} succeeded)")
    print(f"control steps: {steps} ({steps / len(rows):.0f} per episode)")
    print("share of episode time:")
    for c, v in shares.items():
        print(f"  {c:9s} {v:7.1f} s  {100 * v / wall:5.1f} %")
    print(f"KB and rules per control step, everything: {1000 * shares['kb'] / max(steps, 1):.2f} ms "
          f"(target < 5 ms); the monitor's own updates: {1000 * monitor_kb / max(steps, 1):.2f} ms")
    print(f"KB and rules share of an episode: {100 * shares['kb'] / wall:.1f} % (target < 10 %)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
