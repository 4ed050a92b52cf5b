"""Benchmark of grasp planning: candidates sampled, scored and collision-checked per second, and the latency
of one plan for an object in an 8-object scene (target: under 100 ms on one CPU core).

Run:  MUJOCO_GL=egl .venv/bin/python bench/grasp.py [--plans 10]

The stage rates are on the simulator's models (oracle). The last lines time a whole ``Pipeline.plan`` (scene
geometry, checker, plan) in perceived mode beside oracle mode on the same scene, in the same run, as a ratio.

The plan's time is broken into its stages in the same run, so the share of each is a ratio that holds on
a slower or busier machine: sampling, eq. 3, collision checks, and the Prolog choice among candidates.
"""

from __future__ import annotations

import argparse
import statistics
import time

from affordkb.grasp.collision import CollisionChecker
from affordkb.grasp.planner import GraspPlanner, PlanSettings
from affordkb.grasp.sampler import sample_antipodal
from affordkb.grasp.scores import stability
from affordkb.pipeline import Pipeline
from affordkb.sim.poses import object_geometry, scene_geometries


def rate(fn, n_items, repeats=5) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return n_items / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plans", type=int, default=10)
    args = ap.parse_args()
    print(f"command: MUJOCO_GL=egl .venv/bin/python bench/grasp.py --plans {args.plans}")
    p = Pipeline("clutter", encoder="lexical", perception="oracle")
    p.reset()
    p.perceive(target="mug0")
    target = object_geometry(p.env, "mug0")
    t0 = time.perf_counter()
    checker = CollisionChecker.from_geometries(scene_geometries(p.env), p.env.layout.table_top, preshape=False)
    build_ms = (time.perf_counter() - t0) * 1e3
    cands = sample_antipodal(target, n=300, seed=0)
    print(f"scene: {len(p.layout.models)} objects; target mug0; scene checker built in {build_ms:.0f} ms "
          "(once per scene)")
    print(f"sample_antipodal: {rate(lambda: sample_antipodal(target, n=300, seed=0), len(cands)):,.0f} candidates/s "
          f"({len(cands)} from 300 contact pairs)")
    print(f"eq. 3 stability:  {rate(lambda: stability(cands, target.com), len(cands)):,.0f} candidates/s")
    sub = cands[:200]
    print(f"collision checks: {rate(lambda: [checker.hits(c, target, steps=1) for c in sub], len(sub), 2):,.0f} "
          "candidates/s (hand at the grasp, approach 10 cm, lift 30 cm)")
    for label, settings in (("default (300 pairs)", PlanSettings()),
                            ("small (100 pairs, 2 free per part)", PlanSettings(candidates=100, free_per_part=2))):
        planner = GraspPlanner(p.engine, settings)
        totals, stages = [], {"sample_score_check": [], "reason": []}
        for seed in range(args.plans):
            planner.settings.seed = seed
            t0 = time.perf_counter()
            plan = planner.plan("clutter", "pouring", target, checker, "full", explain=False)
            totals.append((time.perf_counter() - t0) * 1e3)
            for k in stages:
                stages[k].append(plan.timings[k])
        med = statistics.median(totals)
        share = {k: statistics.median(v) / med for k, v in stages.items()}
        print(f"one full plan, {label}: median {med:.0f} ms, max {max(totals):.0f} ms over {args.plans} seeds "
              f"(target 100 ms: {med / 100:.1f}x); sampling+scoring+checks {share['sample_score_check']:.0%}, "
              f"Prolog choice {share['reason']:.0%}; acceptable grasps in the last plan: {len(plan.ranked)}")
    perceived_vs_oracle(p, args.plans)


def perceived_vs_oracle(p: Pipeline, n: int) -> None:
    """Pipeline.plan for pouring with mug0, perceived and oracle in turn on one scene (what a run calls)."""
    times: dict[str, list[float]] = {"perceived": [], "oracle": []}
    ranked: dict[str, int] = {}
    for mode in ("perceived", "oracle") * n:
        p.use_perception(mode)
        p.perceive(target="mug0")
        t0 = time.perf_counter()
        plan, _t, _c = p.plan("pouring", "mug0", "full")
        times[mode].append((time.perf_counter() - t0) * 1e3)
        ranked[mode] = len(plan.ranked)
    med = {m: statistics.median(v) for m, v in times.items()}
    for m in times:
        print(f"Pipeline.plan, {m}: median {med[m]:.0f} ms, max {max(times[m]):.0f} ms over {n} plans "
              f"(acceptable grasps in the last: {ranked[m]})")
    print(f"perceived / oracle: {med['perceived'] / med['oracle']:.2f}x")


if __name__ == "__main__":
    main()
