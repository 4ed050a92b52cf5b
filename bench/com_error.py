"""Benchmark of perception's centre of mass: the completed-hull estimate against the old part-box one.

Run:  MUJOCO_GL=egl .venv/bin/python bench/com_error.py [--seeds 3] [--size 256] [--scenes clutter kitchen]

For each built-in scene (sim/builtin.py SCENES) and seed, the agentview camera is rendered once exact and once
with sensor noise on (a Kinect-like depth, sim/depth_noise.py, and a learned detector's masks,
perception/detectors/sim.py SegmentationNoise), the scene graph is built, and each perceived object's centre
of mass is compared with the simulator's (the truth, read only here, to judge):
  - new: the volume-weighted centroid of the parts' completed hulls (perception/completion.py), what the scene
    graph writes when the frame shows the table;
  - old: the part-box model (perception/objects.py box_mass_model), the fallback without a table.
Figures printed, per condition: per category and overall, the mean and 95th percentile of the error (mm) of
both estimates; "shape", the new estimate's mean error against the true model's centroid at one uniform
density (the volume-weighted centroid of its convex pieces), which leaves out what the uniform-density
assumption costs (a knife's steel blade outweighs its wooden handle); the completed geometry's bounding-box
IoU with the true model's; "mass x", the median of the perceived mass (the completed hull's volume times the
category's density) over the simulator's, which sizes the grip (grasp/force.py); how far the fitted table plane
lies from the layout's table top; the worst objects.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from affordkb.kb.store import knowledge_graph
from affordkb.perception.completion import hull_mass, perceived_geometry
from affordkb.perception.detectors.sim import SegmentationNoise, SimDetector
from affordkb.perception.objects import box_mass_model
from affordkb.perception.scene_graph import SceneGraphBuilder
from affordkb.perception.sources import frame_from_sim
from affordkb.sim.builtin import SCENES, builtin_scene
from affordkb.sim.camera import Cameras
from affordkb.sim.depth_noise import DepthNoise
from affordkb.sim.env import make_env
from affordkb.sim.params import ROBOT_BASE
from affordkb.sim.poses import object_geometry, object_mass

CONDITIONS = ("exact", "noisy")


def box_iou(a: np.ndarray, b: np.ndarray) -> float:
    """IoU of two axis-aligned boxes given as [[lo], [hi]]."""
    inter = np.prod(np.clip(np.minimum(a[1], b[1]) - np.maximum(a[0], b[0]), 0, None))
    return float(inter / (np.prod(a[1] - a[0]) + np.prod(b[1] - b[0]) - inter))


def measure(builder: SceneGraphBuilder, env, cams: Cameras, rows: list, table: list, where: str) -> None:
    """Perceive one frame and append (category, new error, old error, IoU, shape error, where, mass ratio) per object
    of the scene."""
    graph = builder.build(frame_from_sim(cams.render("agentview")))
    if graph.support is None:
        table.append(np.nan)
        return
    table.append(graph.support.z - env.layout.table_top)
    for o in graph.objects:
        if o.name not in env.layout.names:
            continue
        truth = object_geometry(env, o.name)
        old = box_mass_model(o, None)[1]
        geom = perceived_geometry(o, graph.support, builder.know)
        uniform = hull_mass({str(k): [m.vertices] for k, (_p, m) in enumerate(truth.all_pieces)})[1]
        rows.append((str(o.category).split("#")[-1], float(np.linalg.norm(o.centre_of_mass - truth.com)),
                     float(np.linalg.norm(old - truth.com)), box_iou(geom.bounds, truth.bounds),
                     float(np.linalg.norm(o.centre_of_mass - uniform)), f"{where} {o.name}",
                     o.mass / object_mass(env, o.name) if o.mass else np.nan))


def report(condition: str, rows: list, table: list, worst: int) -> None:
    by_cat: dict[str, list] = defaultdict(list)
    for r in rows:
        by_cat[r[0]].append((*r[1:5], r[6]))
    print(f"\n{condition}: {len(rows)} objects in {len(table)} frames; table plane found in "
          f"{int(np.isfinite(table).sum())}, |z - table top| mean {np.nanmean(np.abs(table)) * 1e3:.1f} mm, "
          f"max {np.nanmax(np.abs(table)) * 1e3:.1f} mm")
    print(f"{'category':<14}{'n':>4}  {'new mean':>9}{'new p95':>9}  {'old mean':>9}{'old p95':>9}  {'shape':>6}"
          f"  {'IoU':>5}  {'mass x':>6}")
    for cat, vals in [*sorted(by_cat.items()), ("overall", [(*r[1:5], r[6]) for r in rows])]:
        v = np.array(vals)
        new, old = v[:, 0] * 1e3, v[:, 1] * 1e3
        print(f"{cat:<14}{len(v):>4}  {new.mean():>9.1f}{np.percentile(new, 95):>9.1f}  "
              f"{old.mean():>9.1f}{np.percentile(old, 95):>9.1f}  {v[:, 3].mean() * 1e3:>6.1f}  {v[:, 2].mean():>5.2f}"
              f"  {np.nanmedian(v[:, 4]):>6.2f}")
    for r in sorted(rows, key=lambda r: -r[1])[:worst]:
        print(f"  worst: {r[5]}: new {r[1] * 1e3:.1f} mm, old {r[2] * 1e3:.1f} mm, IoU {r[3]:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--size", type=int, default=256, help="image width and height (px)")
    ap.add_argument("--scenes", nargs="*", default=list(SCENES), choices=list(SCENES))
    ap.add_argument("--worst", type=int, default=5, help="also list this many objects with the largest new error")
    args = ap.parse_args()
    print(f"command: MUJOCO_GL=egl .venv/bin/python bench/com_error.py --seeds {args.seeds} --size {args.size} "
          f"--scenes {' '.join(args.scenes)} --worst {args.worst}")
    t0 = time.perf_counter()
    builder = SceneGraphBuilder(knowledge_graph(), encoder="lexical", robot_base=ROBOT_BASE)
    exact_detector = builder.detector
    rows: dict[str, list] = {c: [] for c in CONDITIONS}
    table: dict[str, list] = {c: [] for c in CONDITIONS}
    for scene in args.scenes:
        for seed in range(args.seeds):
            env = make_env(builtin_scene(scene, seed)[0])
            env.settle()
            builder.detector = exact_detector
            where = f"{scene} seed {seed}"
            measure(builder, env, Cameras(env, args.size, args.size), rows["exact"], table["exact"], where)
            builder.detector = SimDetector(noise=SegmentationNoise.from_settings(), seed=seed)
            cams = Cameras(env, args.size, args.size, depth_noise=DepthNoise.from_settings(), seed=seed)
            measure(builder, env, cams, rows["noisy"], table["noisy"], where)
            env.close()
    for c in CONDITIONS:
        report(c, rows[c], table[c], args.worst)
    print(f"\n{len(args.scenes)} scenes x {args.seeds} seeds in {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
