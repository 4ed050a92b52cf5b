"""Benchmark of perception: scene-graph build time for 8 and 20 objects, and one risk update.

Run:  MUJOCO_GL=egl .venv/bin/python bench/scene_graph.py [--repeats 20]

Figures printed:
  - full build (detect, ground, measure, relations, affordances, risk, triples) of one 256x256 frame for a
    scene of 8 and of 20 objects, and, beside it, the render of that frame (the baseline every build pays);
  - one risk update: the gripped object moved, then eq. 2 against every other object, for 20 objects
    (target: under 1 ms, so monitoring could run at a real Franka's 1 kHz), with the exact FCL distance
    calls the broad phase let through.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from affordkb.kb.store import knowledge_graph
from affordkb.perception.scene_graph import SceneGraphBuilder
from affordkb.perception.sources import frame_from_sim
from affordkb.sim.camera import Cameras
from affordkb.sim.env import make_env
from affordkb.sim.params import ROBOT_BASE
from affordkb.sim.scene import PlacementError, SceneBuilder, clutter_scene

SMALL = ("Butter", "Can", "Box", "Cup", "Mug", "Bowl", "CookieBox", "Bottle")


def crowd(n: int, seed: int = 0):
    """n objects spread over the table's regions (small categories, so that they fit)."""
    b = SceneBuilder(seed=seed)
    regions = ("center", "front", "left", "right")
    placed = 0
    for i in range(n * 3):
        try:
            b.add(SMALL[i % len(SMALL)], region=regions[i % len(regions)])
            placed += 1
        except PlacementError:
            continue
        if placed == n:
            break
    return b.build()


def timed(fn, repeats: int) -> tuple[float, float]:
    xs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        xs.append(time.perf_counter() - t0)
    return statistics.median(xs), max(xs)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=20)
    args = ap.parse_args()
    print(f"command: MUJOCO_GL=egl .venv/bin/python bench/scene_graph.py --repeats {args.repeats}")
    builder = SceneGraphBuilder(knowledge_graph(), robot_base=ROBOT_BASE)
    print(f"grounding encoder: {builder.grounder.encoder_name}")
    for label, layout in (("8 objects (clutter)", clutter_scene("Mug", seed=0)), ("20 objects", crowd(20))):
        env = make_env(layout)
        env.settle()
        cams = Cameras(env)
        frame = frame_from_sim(cams.render("birdview"))
        target = builder.build(frame).objects[0].name  # also warms the encoders' caches
        render_s, _ = timed(lambda c=cams: c.render("birdview"), args.repeats)
        build_s, build_max = timed(lambda f=frame, t=target: builder.build(f, target=t), args.repeats)
        graph = builder.build(frame, target=target)
        print(f"{label}: {len(graph.objects)} perceived, {graph.triplets()} triplets; "
              f"build median {build_s * 1e3:.1f} ms (max {build_max * 1e3:.1f}); render {render_s * 1e3:.1f} ms; "
              f"build/render {build_s / render_s:.2f}")
        if len(graph.objects) >= 20 or label.startswith("20"):
            from affordkb.perception.risk import risk_edges

            bodies = [builder.body(o) for o in graph.objects]
            held = bodies[0]
            rng = np.random.default_rng(0)
            xs, calls = [], []
            for _ in range(1000):
                delta = np.eye(4)
                delta[:3, 3] = rng.normal(0, 0.01, 3)
                t0 = time.perf_counter()
                held.move(delta)
                stats = risk_edges(bodies, source=held.name)
                xs.append(time.perf_counter() - t0)
                calls.append(stats.exact_calls)
            xs.sort()
            print(f"risk update of {held.name} against {len(bodies) - 1} objects: p50 {xs[500] * 1e3:.3f} ms, "
                  f"p99 {xs[990] * 1e3:.3f} ms (target < 1 ms); exact FCL calls per update: "
                  f"{statistics.mean(calls):.1f} of {len(bodies) - 1} pairs")


if __name__ == "__main__":
    main()
