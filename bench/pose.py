"""Pose stage speed on one core: estimation from scratch and a tracking update, per frame per object.

Run:  MUJOCO_GL=egl .venv/bin/python bench/pose.py [--categories Mug,Bottle,Bowl,Can,Box,Hammer] [--frames 12]
                                                   [--rounds 3] [--seed 0] [--cpu N | --no-pin]

Each object is the target of a cluttered scene rendered as `affordkb pose-eval` renders it (tasks/pose_eval.py
render_sequence: the camera swings, the object slides and turns, sensor and detector noise on); rendering is not
timed. On those frames, with anchors cut from the (noisy) detections and the object's exported mesh as the
reference:

  - from scratch: ObjectTracker(filter=False).observe on every frame (cut the anchor, the global search over the
    orientation hypotheses, coarse and fine ICP, the covariance);
  - tracking update: ObjectTracker.observe on the next frame while tracking (cut, ICP refined from the
    filter's prediction, the Kalman correction), frames 1.. after an untimed initialisation on frame 0;
  - predict only: PoseTracker.predict (the filter between frames, at the control rate) and the same through
    ObjectTracker.predict.

Targets (the paper's stage at a usable rate): estimation from scratch under 150 ms, a tracking update under
10 ms. Figures are wall time per call, median and 90th percentile, with BLAS/OpenMP limited to one thread and
the process pinned to one CPU (small_gicp's align runs on one thread already).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS", "BLIS_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy is imported: one core
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections import Counter  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from affordkb.pose import metrics  # noqa: E402
from affordkb.pose.object_tracker import ObjectTracker  # noqa: E402
from affordkb.pose.reference import from_mesh  # noqa: E402
from affordkb.pose.track import PoseTracker  # noqa: E402
from affordkb.tasks.pose_eval import pose_eval_params, render_sequence  # noqa: E402

DEFAULT_CATEGORIES = "Mug,Bottle,Bowl,Can,Box,Hammer"
TARGET_SCRATCH_MS, TARGET_TRACK_MS = 150.0, 10.0


def one_thread() -> str:
    """Limit the native thread pools to one thread; say how."""
    try:
        from threadpoolctl import threadpool_info, threadpool_limits
    except ImportError:
        return "env vars only (threadpoolctl not installed)"
    threadpool_limits(1)
    pools = ", ".join(sorted({f"{p['internal_api']}={p['num_threads']}" for p in threadpool_info()})) or "none"
    return f"threadpoolctl: {pools}"


def pin(cpu: int | None) -> str:
    if cpu is None or not hasattr(os, "sched_setaffinity"):
        return "not pinned"
    os.sched_setaffinity(0, {cpu})
    return f"pinned to CPU {cpu}"


def pct(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else float("nan")


def adds(pose, truth, pts) -> float:
    return metrics.adds(pose[:3, :3], pose[:3, 3], truth[:3, :3], truth[:3, 3], pts)


def time_scratch(seq, reference, rounds: int, pts) -> tuple[list[float], list[float], Counter]:
    ms, err, status = [], [], Counter()
    for _ in range(rounds):
        tracker = ObjectTracker(seq.name, reference, filter=False)
        for sf in seq.frames:
            if sf.detection is None:
                status["missed"] += 1
                continue
            t0 = time.perf_counter()
            obs = tracker.observe(sf.frame, *sf.detection)
            ms.append((time.perf_counter() - t0) * 1e3)
            status[obs.status] += 1
            if obs.estimate is not None:
                err.append(adds(obs.estimate.pose, sf.pose, pts))
    return ms, err, status


def time_tracking(seq, reference, rounds: int, pts) -> tuple[list[float], list[float], Counter]:
    ms, err, status = [], [], Counter()
    for _ in range(rounds):
        tracker = ObjectTracker(seq.name, reference)
        started = False
        for sf in seq.frames:
            if sf.detection is None:
                status["missed"] += 1
                continue
            if not started:  # frame 0: the initialisation from scratch, not a tracking update
                started = tracker.observe(sf.frame, *sf.detection).status == "initialised"
                continue
            tracking = tracker.state == "tracking"
            t0 = time.perf_counter()
            obs = tracker.observe(sf.frame, *sf.detection)
            dt = (time.perf_counter() - t0) * 1e3
            status[obs.status] += 1
            if tracking:
                ms.append(dt)
            if tracker.pose is not None:
                err.append(adds(tracker.pose, sf.pose, pts))
    return ms, err, status


def time_predict(n: int = 20000) -> tuple[float, float]:
    """Microseconds per PoseTracker.predict and per ObjectTracker.predict (its wrapper), at a 500 Hz step."""
    f = PoseTracker()
    T = np.eye(4)
    T[:3, 3] = (0.1, 0.2, 0.8)
    f.initialise(T, np.diag([1e-4] * 3 + [1e-6] * 3), 0.0)
    f._w, f._v = np.array([0.1, 0.0, 0.3]), np.array([0.05, 0.0, 0.0])  # moving: the rotation's Exp is not skipped
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        f.predict(k * 2e-5)  # 20 us steps: 0.4 s in all, within max_coast_s, so the track never drops
    raw = (time.perf_counter() - t0) / n * 1e6
    ot = ObjectTracker("x", None)
    ot.filter = PoseTracker()
    ot.filter.initialise(T, np.diag([1e-4] * 3 + [1e-6] * 3), 0.0)
    t0 = time.perf_counter()
    for k in range(1, n + 1):
        ot.predict(k * 2e-5)
    wrapped = (time.perf_counter() - t0) / n * 1e6
    return raw, wrapped


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--categories", default=DEFAULT_CATEGORIES, help=f"objects (default {DEFAULT_CATEGORIES})")
    ap.add_argument("--frames", type=int, default=12, help="frames per object's sequence (default 12)")
    ap.add_argument("--rounds", type=int, default=3, help="passes over each sequence (default 3)")
    ap.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    cpu = ap.add_mutually_exclusive_group()
    cpu.add_argument("--cpu", type=int, help="the CPU to pin to (default: the first this process may use)")
    cpu.add_argument("--no-pin", action="store_true", help="do not pin the process to one CPU")
    args = ap.parse_args(argv)
    if args.frames < 2 or args.rounds < 1:
        ap.error("--frames must be 2 or more and --rounds 1 or more")

    threads = one_thread()
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    pinned = "not pinned" if args.no_pin else pin(args.cpu if args.cpu is not None else (allowed or [None])[0])
    params = dataclasses.replace(pose_eval_params(), frames=args.frames)
    cats = [c.strip() for c in args.categories.split(",") if c.strip()]

    cmd = " ".join(["MUJOCO_GL=" + os.environ["MUJOCO_GL"], ".venv/bin/python", "bench/pose.py", *sys.argv[1:]])
    print(f"command: {cmd}")
    print(f"one core: {threads}; {pinned}; {params.size}x{params.size} frames, {params.occluders} occluders, "
          f"depth noise {'on' if params.depth_noise else 'off'}, detector noise "
          f"{'on' if params.segmentation_noise else 'off'}; {args.frames} frames x {args.rounds} rounds per object")
    header = (f"{'object':12s} {'scratch median':>14s} {'p90':>7s} {'ADD-S':>7s}   {'track median':>12s} {'p90':>7s} "
              f"{'ADD-S':>7s}  statuses (tracking)")
    rows, all_scratch, all_track, render_s = [], [], [], 0.0
    with tempfile.TemporaryDirectory(prefix="affordkb-bench-pose-") as tmp:
        for cat in cats:
            t0 = time.perf_counter()
            seq = render_sequence(cat, args.seed, params, Path(tmp))
            render_s += time.perf_counter() - t0
            reference = from_mesh(seq.mesh, seq.symmetry)
            pts = reference.points[:: max(1, len(reference.points) // 1000)]
            p = ObjectTracker(seq.name, reference).params.estimate
            reference.prepared(p.voxel_m), reference.prepared(p.coarse_voxel_m)  # made once per reference
            s_ms, s_err, s_status = time_scratch(seq, reference, args.rounds, pts)
            t_ms, t_err, t_status = time_tracking(seq, reference, args.rounds, pts)
            all_scratch += s_ms
            all_track += t_ms
            rows.append((cat, s_ms, s_err, t_ms, t_err, t_status, s_status))
    raw_us, wrapped_us = time_predict()

    print(header)
    for cat, s_ms, s_err, t_ms, t_err, t_status, s_status in rows:
        lost = s_status.get("lost", 0)
        statuses = ", ".join(f"{k} {v}" for k, v in sorted(t_status.items()))
        print(f"{cat:12s} {statistics.median(s_ms):11.1f} ms {pct(s_ms, 90):7.1f} "
              f"{(statistics.median(s_err) * 1e3 if s_err else float('nan')):5.1f}mm   "
              f"{(statistics.median(t_ms) if t_ms else float('nan')):9.1f} ms {pct(t_ms, 90):7.1f} "
              f"{(statistics.median(t_err) * 1e3 if t_err else float('nan')):5.1f}mm  {statuses}"
              + (f"; scratch lost {lost}" if lost else ""))
    print(f"{'overall':12s} {statistics.median(all_scratch):11.1f} ms {pct(all_scratch, 90):7.1f} {'':7s}   "
          f"{(statistics.median(all_track) if all_track else float('nan')):9.1f} ms {pct(all_track, 90):7.1f}")
    ms, mt = statistics.median(all_scratch), (statistics.median(all_track) if all_track else float("nan"))
    print(f"target: from scratch < {TARGET_SCRATCH_MS:.0f} ms: median {ms:.1f} ms, p90 {pct(all_scratch, 90):.1f} ms "
          f"({'met' if ms < TARGET_SCRATCH_MS else 'NOT met'} at the median, "
          f"{np.mean(np.array(all_scratch) < TARGET_SCRATCH_MS) * 100:.0f} % of frames under)")
    if all_track:
        print(f"target: tracking update < {TARGET_TRACK_MS:.0f} ms: median {mt:.1f} ms, "
              f"p90 {pct(all_track, 90):.1f} ms "
              f"({'met' if mt < TARGET_TRACK_MS else 'NOT met'} at the median, "
              f"{np.mean(np.array(all_track) < TARGET_TRACK_MS) * 100:.0f} % of frames under)")
    print(f"predict only: PoseTracker.predict {raw_us:.1f} us, ObjectTracker.predict {wrapped_us:.1f} us per call")
    print(f"(rendering the {len(cats)} sequences, not timed above: {render_s:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
