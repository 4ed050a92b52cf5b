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

With --engine local,ray (issue 18) it measures the pools instead: the same trials through `affordkb run`'s local
process pool and through Ray actors (a local Ray instance of --workers CPUs, or the cluster at --address), side by
side, in this order. Each pool's start (processes or actors, models loaded) and its idle end are left out: the
steady span runs from the WORKERS-th trial's return to the (N-WORKERS+1)-th, while every worker has work. In it:
  wall      worker seconds per trial (WORKERS x span / trials returned in it), and the share of them spent outside
            trials (a trial runs for its row's seconds before it returns): handing trials over, rows coming back
  CPU       CPU seconds per trial of this process and every process under it (the pool's workers; for a local Ray
            instance also its raylet, GCS and helpers): what the pool costs beyond the trials, less sensitive to
            other load on the machine than wall time (not counted for a cluster at --address)
Target: Ray's overhead per trial under 5 % beyond the local pool's.
  MUJOCO_GL=egl python bench/task_runs.py --engine local,ray --tasks place_in_container --method geometry \
      --trials 8 --workers 2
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
    ap.add_argument("--engine", default="", metavar="E[,E]",
                    help="local, ray or both (comma list): time the run's pools on the same trials instead")
    ap.add_argument("--workers", type=int, default=2, help="with --engine: worker processes or Ray actors")
    ap.add_argument("--address", help="with --engine ray: a Ray cluster (auto|HOST:PORT); default a local instance")
    ap.add_argument("--perception", default="perceived", help="with --engine: perceived or oracle")
    args = ap.parse_args()
    if args.engine:
        return compare_engines(args)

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


def compare_engines(args) -> int:
    """The same trials through each engine's pool, and what each pool costs per trial beyond the trial."""
    import tempfile

    import psutil

    from affordkb.tasks import runner
    from affordkb.tasks.methods import METHODS

    engines = [e.strip() for e in args.engine.split(",") if e.strip()]
    trials = runner.plan_trials(args.tasks, [METHODS[args.method]], args.trials, 0, perception=(args.perception,))
    w = args.workers
    if len(trials) < 2 * w:
        raise SystemExit(f"--engine needs at least {2 * w} trials for {w} workers: the first and the last trial of "
                         "each worker are not timed (starting up, idling at the end)")
    me = psutil.Process()

    def cpu() -> float:
        total = 0.0
        for p in (me, *me.children(recursive=True)):
            try:
                t = p.cpu_times()
                total += t.user + t.system + t.children_user + t.children_system
            except psutil.Error:
                pass
        return total

    back: list[tuple[float, float, dict]] = []  # (when the driver got it, CPU seconds then, the row), as they came
    record = runner._record

    def stamped(row, done, log, bar):
        back.append((time.perf_counter(), cpu(), row))
        record(row, done, log, bar)

    runner._record = stamped
    figures, rows = {}, {}
    try:
        for engine in engines:
            back.clear()
            with tempfile.TemporaryDirectory(prefix="bench-engines-") as out:
                t0 = time.perf_counter()
                runner.run(trials, out, workers=w, progress=False, engine=engine,
                           address=args.address if engine == "ray" else None)
                wall = time.perf_counter() - t0
            rows[engine] = {runner.row_key(r): r for _, _, r in back}
            figures[engine] = {"trials": len(back), "wall": wall, "start": back[0][0] - t0, **steady(back, w)}
            if engine == "ray" and args.address:
                figures[engine]["cpu"] = float("nan")  # the cluster's processes are not under this one
            print(f"  {engine}: {len(back)} trials in {wall:.1f} s", file=sys.stderr)
    finally:
        runner._record = record

    print(f"bench/task_runs.py --engine {args.engine} --tasks {' '.join(args.tasks)} --trials {args.trials} "
          f"--method {args.method} --perception {args.perception} --workers {w}"
          + (f" --address {args.address}" if args.address else ""))
    print(f"  {'':34s}" + "".join(f"{e:>10s}" for e in engines))
    for name, key, fmt in (("trials", "trials", "{:10d}"), ("wall s, pool start included", "wall", "{:10.1f}"),
                           ("first trial back after s", "start", "{:10.1f}"),
                           ("steady: episodes/min", "per_min", "{:10.2f}"),
                           ("  worker s per trial", "slot", "{:10.2f}"),
                           ("    inside the trial", "inside", "{:10.2f}"),
                           ("    outside (% of worker s)", "share", "{:10.2f}"),
                           ("  CPU s per trial, all processes", "cpu", "{:10.2f}")):
        print(f"  {name:34s}" + "".join(fmt.format(figures[e][key]) for e in engines))
    if {"local", "ray"} <= set(figures):
        lo, ra = figures["local"], figures["ray"]
        print(f"Ray's overhead per trial beyond the local pool's (target < 5 %): outside trials "
              f"{ra['share'] - lo['share']:+.2f} % of a trial's worker time; CPU "
              f"{ra['cpu'] - lo['cpu']:+.2f} s, {100 * (ra['cpu'] - lo['cpu']) / lo['cpu']:+.1f} %; worker s per "
              f"trial {100 * (ra['slot'] - lo['slot']) / lo['slot']:+.1f} % (the machine's other load in it)")
        timings = {"seconds", "phase_seconds", "kb_seconds", "code", "log"}  # the log's lines carry wall times

        def kept(r: dict) -> dict:
            return {k: v for k, v in r.items() if k not in timings}

        same = rows["local"].keys() == rows["ray"].keys() and all(
            kept(r) == kept(rows["ray"][key]) for key, r in rows["local"].items())
        print(f"rows equal but for timings and log lines: {'yes' if same else 'NO'}")
    return 0


def steady(back: list[tuple[float, float, dict]], w: int) -> dict:
    """Throughput, worker time and CPU per trial while every worker has work: from the w-th return (every worker
    has, as a rule, loaded its models and run a trial) to the (N-w+1)-th (after it a worker finds the queue empty).
    A trial ran inside [return - its seconds, return]; the rest of the span's worker time is the pool's."""
    (t0, cpu0, _), (t1, cpu1, _) = back[w - 1], back[len(back) - w]
    span = t1 - t0
    busy = sum(max(0.0, min(t, t1) - max(t - r["seconds"], t0)) for t, _, r in back)
    n = len(back) - 2 * w + 1  # returns in (t0, t1]
    slot = w * span / n
    share = 1 - busy / (w * span)
    return {"per_min": 60 * n / span, "slot": slot, "inside": slot * (1 - share), "share": 100 * share,
            "cpu": (cpu1 - cpu0) / n}


if __name__ == "__main__":
    sys.exit(main())
