"""Benchmark of grasp planning: one plan for the mug in the 8-object clutter (target: median under 50 ms on one
core, issue 17), and the stages it is made of, each beside a baseline measured in the same run.

Run:  MUJOCO_GL=egl .venv/bin/python bench/grasp.py [--plans 10]

Figures printed:
  - the collision checks per second, batched separating axes (ours) beside fcl's GJK per box-piece pair with one
    fcl object per swept box (how the checker worked before), on the same candidates, and whether they agree;
  - one full plan (GraspPlanner.plan, explain off), oracle and perceived, over --plans seeds: median and max, the
    share of sampling, checks and the Prolog choice, and the same plan given every candidate checked first (the
    baseline: what checking in the rules' rank order saves), with the chosen grasp's part and scores per seed in
    both (they must be the same grasp: the lazy plan is exact);
  - Pipeline.plan (scene geometry, checker, plan, explanation) perceived beside oracle, as a run calls it.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import fcl

from affordkb.geometry.bodies import convex
from affordkb.geometry.sweeps import sweep
from affordkb.grasp.collision import CollisionChecker
from affordkb.grasp.planner import GraspPlanner
from affordkb.grasp.sampler import sample_antipodal
from affordkb.grasp.scores import stability
from affordkb.pipeline import Pipeline


def best_of(fn, repeats=5) -> float:
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def fcl_hits(checker: CollisionChecker, geoms: dict, c, target) -> set[str]:
    """The baseline check: every swept hand box an fcl object, tested against each object's fcl pieces through an
    AABB-tree manager (targets' pads and lift left out as the checker does), as the checker did before batching."""
    names = set()
    for phase, ph in checker.phases(c, steps=1).items():
        boxes = [sweep(ph.start[i], ph.offset[i]) for i in range(len(ph.kinds))]
        for name, g in geoms.items():
            if name == target.name and phase == "lift":
                continue
            pieces = [convex(m.vertices) for _p, m in g.all_pieces]
            mine = [b for b, k in zip(boxes, ph.kinds) if not (name == target.name and k == "pad")]
            if any(fcl.collide(b, q, fcl.CollisionRequest(), fcl.CollisionResult()) for b in mine for q in pieces):
                names.add(name)
        low = min(ph.start[:, :, 2].min(), (ph.start + ph.offset[:, None])[:, :, 2].min())
        if checker.table_top is not None and low < checker.table_top:
            names.add("table")
    return names


def checks(p: Pipeline, target, checker: CollisionChecker, geoms: dict) -> None:
    cands = sample_antipodal(target, n=300, seed=0)
    sub = cands[:200]
    ours = best_of(lambda: checker.hits_many(sub, target), 3)
    hits = checker.hits_many(sub, target)
    t0 = time.perf_counter()
    base = [fcl_hits(checker, geoms, c, target) for c in sub[:40]]
    theirs = (time.perf_counter() - t0) / 40 * len(sub)
    same = all(set().union(*h.values()) == b for h, b in zip(hits, base))
    print(f"collision checks (grasp, approach 10 cm, lift 30 cm): batched separating axes {len(sub) / ours:,.0f} "
          f"candidates/s, fcl per pair {len(sub) / theirs:,.0f} candidates/s: {theirs / ours:.1f}x; "
          f"the same names hit on the 40 compared: {same}")


def plans(p: Pipeline, mode: str, n: int) -> None:
    """GraspPlanner.plan for pouring with mug0 as Pipeline.plan sets it up, over n seeds; beside it the same plan
    given every candidate checked first."""
    p.use_perception(mode)
    p.perceive(target="mug0")
    geoms, table_top = p.scene_geometry()
    target = geoms["mug0"]
    checker = CollisionChecker.from_geometries(geoms, table_top, preshape=False, self_margin=p.self_margin())
    if mode == "oracle":
        checks(p, target, checker, geoms)
    planner = GraspPlanner(p.engine, dataclasses.replace(p.planner.settings, min_part_samples=p.min_part_samples()))
    lazy, every, stages, picks = [], [], {"sample": [], "check": [], "reason": []}, []
    for seed in range(n):
        planner.settings.seed = seed
        t0 = time.perf_counter()
        plan = planner.plan(p.scene, "pouring", target, checker, "full", explain=False)
        lazy.append((time.perf_counter() - t0) * 1e3)
        for k in stages:
            stages[k].append(plan.timings[k])
        t0 = time.perf_counter()
        all_checked = planner.candidates(target, checker)
        full = planner.plan(p.scene, "pouring", target, checker, "full", candidates=all_checked, explain=False)
        every.append((time.perf_counter() - t0) * 1e3)
        picks.append((seed, plan.best, full.best, plan.candidates - plan.unchecked
                      - sum(v for k, v in plan.rejected.items() if k in ("not_functional_part", "forbidden_part"))))
    med, base = statistics.median(lazy), statistics.median(every)
    share = {k: statistics.median(v) / med for k, v in stages.items()}
    print(f"one full plan, {mode}: median {med:.0f} ms, max {max(lazy):.0f} ms over {n} seeds (target 50 ms: "
          f"{med / 50:.1f}x); sampling {share['sample']:.0%}, checks {share['check']:.0%}, "
          f"Prolog {share['reason']:.0%}")
    print(f"  the same plan with every candidate checked first: median {base:.0f} ms ({base / med:.1f}x the plan)")
    same = all((a.id if a else None) == (b.id if b else None) for _s, a, b, _n in picks)
    print(f"  chosen grasp the same as with every candidate checked on all {n} seeds: {same}")
    for seed, a, _b, checked in picks:
        print(f"    seed {seed}: " + (f"{a.part}, s_geom {a.s_geom:.3f}, s_stable {a.s_stable:.3f}, "
                                       f"{a.com_distance * 100:.1f} cm from the CoM" if a else "no grasp")
              + f"; about {checked} candidates checked or vetoed")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--plans", type=int, default=10)
    args = ap.parse_args()
    print(f"command: MUJOCO_GL=egl .venv/bin/python bench/grasp.py --plans {args.plans}")
    p = Pipeline("clutter", encoder="lexical", perception="oracle")
    p.reset()
    p.perceive(target="mug0")
    from affordkb.sim.poses import object_geometry

    target = object_geometry(p.env, "mug0")
    cands = sample_antipodal(target, n=300, seed=0)
    print(f"scene: {len(p.layout.models)} objects; target mug0; {len(cands)} candidates from 300 contact pairs")
    print(f"sample_antipodal: {len(cands) / best_of(lambda: sample_antipodal(target, n=300, seed=0)):,.0f} "
          "candidates/s (seated: every grip site backed off the palm's way)")
    print(f"eq. 3 stability:  {len(cands) / best_of(lambda: stability(cands, target.com)):,.0f} candidates/s")
    for mode in ("oracle", "perceived"):
        plans(p, mode, args.plans)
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
