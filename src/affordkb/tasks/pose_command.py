"""`affordkb pose`, `affordkb pose-eval` and `affordkb meshes`: the pose stage from the command line.

`pose` estimates one object's pose from a built-in scene's camera (or from a saved RGB-D frame and a mesh file)
with anchors cut automatically from the detection; in simulation it also prints ADD and ADD-S against the
simulator's pose, which only the report reads. `pose-eval` prints Table II on rendered sequences.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time

import numpy as np

POSE_HELP = "estimate (and track) one object's 6-DoF pose from RGB-D, with anchors cut from its detection"
POSE_EPILOG = """\
examples:
  affordkb pose --scene clutter --object mug0 --json
  affordkb pose --scene mug --object mug0 --track 2 --show mug-pose.png
  affordkb pose --scene clutter --object mug0 --save-frame frame.npz
  affordkb meshes --scene clutter --out meshes/       (then: --meshes meshes/meshes.ttl)
  affordkb pose --frame frame.npz --mesh meshes/mug0.ply --object mug0

JSON keys: R (3 rows), t (m), fitness, rmse (m), covariance (6 rows: rx ry rz tx ty tz, rotation in the world
frame), reference, seconds; in simulation also add and adds (m, against the simulator's pose).
Exit status 0: a pose; 1: lost (nothing fits); 2: bad input (the message names it).
"""
EVAL_HELP = "Table II on our data: ADD-S, ADD and AR AUC and frames per second over rendered RGB-D sequences"
EVAL_EPILOG = """\
example:
  affordkb pose-eval                          (12 objects x 16 frames x 4 variants, a few minutes)
  affordkb pose-eval --categories Mug,Can --frames 6 --json

Variants: full (mesh reference, automatic anchors, Kalman tracking); no tracking (every frame from scratch);
true-mask anchors (cut from the simulator's masks, not the noisy detector's); model-free (the reference fused
from the anchors; scored on the motion since the first frame). Settings: src/affordkb/tasks/pose_eval.json.
"""
MESH_HELP = "write a built-in scene's object meshes to files and a Turtle file registering them (akb:referenceMesh)"


def add_parsers(sub) -> None:
    sp = sub.add_parser("pose", help=POSE_HELP, description=POSE_HELP, epilog=POSE_EPILOG,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_pose)
    sp.add_argument("--scene", help="built-in scene (affordkb scene --help lists them)")
    sp.add_argument("--object", required=True, help="the object, e.g. mug0")
    sp.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    sp.add_argument("--meshes", metavar="TTL", help="mesh registry (akb:referenceMesh); default: the scene's object "
                    "models exported to a temporary folder")
    sp.add_argument("--model-free", action="store_true", help="no mesh: the reference is fused from the anchors")
    sp.add_argument("--track", type=float, metavar="SECONDS", help="then push the object and track it this long, "
                    "printing the error over time")
    sp.add_argument("--show", metavar="PNG", help="draw the estimated model's outline over the image")
    sp.add_argument("--save-frame", metavar="NPZ", help="also save the frame used (what --frame reads)")
    sp.add_argument("--frame", metavar="NPZ", help="estimate from a saved RGB-D frame instead (no simulator)")
    sp.add_argument("--mesh", metavar="FILE", help="with --frame: the object's mesh (.ply, .obj, .stl)")
    sp.add_argument("--mask", metavar="NPY", help="with --frame: the object's mask (.npy bool), when the frame has "
                    "no segmentation naming the object")
    sp.add_argument("--symmetry", default=None, choices=["none", "rotational", "mirror"],
                    help="with --frame: the object's symmetry (default none; in a scene the knowledge base says)")
    sp.add_argument("--no-noise", action="store_true", help="render depth and masks without the sensor noise models")
    sp.add_argument("--json", action="store_true", help="print JSON")

    sp = sub.add_parser("pose-eval", help=EVAL_HELP, description=EVAL_HELP, epilog=EVAL_EPILOG,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_pose_eval)
    sp.add_argument("--categories", metavar="C[,C...]", help="object categories (default: tasks/pose_eval.json's)")
    sp.add_argument("--frames", type=int, help="frames per sequence (default: tasks/pose_eval.json's)")
    sp.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    sp.add_argument("--json", action="store_true", help="print the rows as JSON")

    sp = sub.add_parser("meshes", help=MESH_HELP, description=MESH_HELP,
                        epilog="example:\n  affordkb meshes --scene clutter --out meshes/",
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_meshes)
    sp.add_argument("--scene", required=True, help="built-in scene")
    sp.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    sp.add_argument("--out", required=True, metavar="DIR", help="folder for NAME.ply and meshes.ttl")


# -- pose ---------------------------------------------------------------------------------------------
def cmd_pose(args) -> int:
    from affordkb.pose.errors import PoseInputError, PoseLost

    if (args.scene is None) == (args.frame is None):
        raise PoseInputError("give --scene NAME (simulated) or --frame FILE (saved RGB-D), not both or neither")
    try:
        out = _pose_from_frame(args) if args.frame else _pose_in_scene(args)
    except PoseLost as e:
        print(f"affordkb pose: lost: {e}", file=sys.stderr)
        return 1
    if args.json:
        from affordkb.kb.answers_json import dumps

        print(dumps(out), file=getattr(args, "json_out", None) or sys.stdout)  # main() sends print() to stderr
    return 0


def _pose_in_scene(args) -> dict:
    from affordkb.kb.namespace import AKB
    from affordkb.kb.store import knowledge_graph
    from affordkb.perception.detectors.sim import SegmentationNoise, SimDetector
    from affordkb.perception.sources import frame_from_sim
    from affordkb.pose import metrics
    from affordkb.pose.errors import PoseInputError
    from affordkb.pose.meshes import export_meshes
    from affordkb.pose.object_tracker import ObjectTracker
    from affordkb.pose.reference import MeshRegistry
    from affordkb.sim.builtin import builtin_scene
    from affordkb.sim.camera import Cameras
    from affordkb.sim.depth_noise import DepthNoise
    from affordkb.sim.env import make_env

    layout, _target = builtin_scene(args.scene, args.seed)
    if args.object not in layout.names:
        raise PoseInputError(f"no object {args.object!r} in scene {args.scene}; objects: {', '.join(layout.names)}")
    category = AKB[layout.model(args.object).category]
    tmp = tempfile.TemporaryDirectory(prefix="affordkb-meshes-")
    registry = MeshRegistry(knowledge_graph(), [args.meshes or export_meshes(layout.models, tmp.name)])
    reference = None if args.model_free else registry.reference(args.object, category)
    symmetry = registry.symmetry(category)
    _say(args, f"scene {args.scene} (seed {args.seed}): settling, rendering ...")
    env = make_env(layout)
    try:
        env.settle()
        noise = not args.no_noise
        cams = Cameras(env, 256, 256, depth_noise=DepthNoise.from_settings() if noise else None, seed=args.seed)
        detector = SimDetector(noise=SegmentationNoise.from_settings() if noise else None, seed=args.seed)

        def look(t: float):
            frame = frame_from_sim(cams.render("agentview"), time=t)
            det = next((d for d in detector.detect(frame) if d.name == args.object), None)
            return frame, det

        frame, det = look(float(env.sim.data.time))
        if det is None:
            raise PoseInputError(f"{args.object} is not detected in the camera's view")
        if args.save_frame:
            frame.save(args.save_frame)
            _say(args, f"wrote {args.save_frame}")
        tracker = ObjectTracker(args.object, reference, symmetry=symmetry)
        t0 = time.perf_counter()
        obs = tracker.observe(frame, det.mask, det.box)
        seconds = time.perf_counter() - t0
        if obs.estimate is None:
            from affordkb.pose.errors import PoseLost

            raise PoseLost(args.object, 0.0, tracker.params.estimate.min_fitness) if obs.status == "lost" \
                else PoseInputError(obs.detail)
        out = _describe(obs.estimate, reference, tracker, seconds)
        truth = env.object_pose_matrix(args.object)
        if reference is not None:
            pts = reference.points
            est = obs.estimate.pose
            out["add"] = metrics.add(est[:3, :3], est[:3, 3], truth[:3, :3], truth[:3, 3], pts)
            out["adds"] = metrics.adds(est[:3, :3], est[:3, 3], truth[:3, :3], truth[:3, 3], pts)
        else:
            out["note"] = "model-free: the pose is of the first view's frame; add and adds need a mesh"
        _print_pose(args, out)
        if args.show:
            _show(args.show, frame, reference, obs.estimate.pose)
        if args.track:
            out["track"] = _track(args, env, look, tracker, reference)
        return out
    finally:
        env.close()
        tmp.cleanup()


def _track(args, env, look, tracker, reference) -> list[dict]:
    """Push the object, step the physics with the arm still, correct at each frame and predict in between."""
    from affordkb.pose import metrics
    from affordkb.sim.skills import hold_action

    joint = env.objects[args.object].free_joint
    d = env.sim.data
    v = np.array(d.get_joint_qvel(joint), dtype=float)
    v[:2] = (0.0, 0.25)  # a sideways shove it slides under: the motion the filter must follow
    d.set_joint_qvel(joint, v)
    dt = env.control_timestep
    every = max(1, round(0.1 / dt))  # a frame every 0.1 s; the filter predicts at each control step between
    rows, action = [], hold_action(env)
    for k in range(int(round(args.track / dt))):
        env.step(action)
        t = float(d.time)
        if (k + 1) % every:
            tracker.predict(t)
            continue
        frame, det = look(t)
        status = "missed" if det is None else tracker.observe(frame, det.mask, det.box).status
        pose, truth = tracker.pose, env.object_pose_matrix(args.object)
        row = {"time": round(t, 3), "status": status}
        if pose is not None and reference is not None:
            row["add"] = metrics.add(pose[:3, :3], pose[:3, 3], truth[:3, :3], truth[:3, 3], reference.points)
            row["adds"] = metrics.adds(pose[:3, :3], pose[:3, 3], truth[:3, :3], truth[:3, 3], reference.points)
        rows.append(row)
        if not args.json:
            errs = f"ADD {row['add'] * 1000:6.1f} mm  ADD-S {row['adds'] * 1000:6.1f} mm" if "add" in row else ""
            print(f"  t {t:5.2f} s  {status:13s} {errs}")
    return rows


def _pose_from_frame(args) -> dict:
    from affordkb.perception.frame import FrameError, RGBDFrame
    from affordkb.pose.errors import PoseInputError
    from affordkb.pose.object_tracker import ObjectTracker
    from affordkb.pose.reference import from_mesh

    if not args.mesh and not args.model_free:
        raise PoseInputError("--frame needs --mesh FILE (or --model-free)")
    try:
        frame = RGBDFrame.load(args.frame)
        frame.validate()
    except (FrameError, OSError, ValueError) as e:
        raise PoseInputError(f"cannot use frame {args.frame}: {e}") from None
    if args.mask:
        mask = np.load(args.mask, allow_pickle=False).astype(bool)
    else:
        ids = [i for i, n in frame.instance_names.items() if n == args.object]
        if not ids or frame.instance_ids is None:
            raise PoseInputError(f"frame {args.frame} has no segmentation naming {args.object}; give --mask FILE.npy")
        mask = frame.instance_ids == ids[0]
    symmetry = args.symmetry or "none"
    reference = None if args.model_free else from_mesh(args.mesh, symmetry)
    tracker = ObjectTracker(args.object, reference, symmetry=symmetry)
    t0 = time.perf_counter()
    obs = tracker.observe(frame, mask)
    if obs.estimate is None:
        from affordkb.pose.errors import PoseLost

        if obs.status == "lost":
            raise PoseLost(args.object, 0.0, tracker.params.estimate.min_fitness)
        raise PoseInputError(obs.detail)
    out = _describe(obs.estimate, reference, tracker, time.perf_counter() - t0)
    _print_pose(args, out)
    if args.show:
        _show(args.show, frame, reference, obs.estimate.pose)
    return out


def _describe(est, reference, tracker, seconds: float) -> dict:
    return {"object": est.name, "R": np.round(est.R, 6).tolist(), "t": np.round(est.t, 6).tolist(),
            "fitness": round(est.fitness, 4), "rmse": round(est.rmse, 6),
            "covariance": [[float(f"{x:.6g}") for x in row] for row in est.covariance],
            "reference": reference.source if reference is not None else "model-free (fused from the anchors)",
            "hypotheses": est.hypotheses, "seconds": round(seconds, 4)}


def _print_pose(args, out: dict) -> None:
    if args.json:
        return
    t = out["t"]
    rpy = _rpy(np.array(out["R"]))
    sd = np.sqrt(np.maximum(np.diag(np.array(out["covariance"])), 0))
    print(f"{out['object']}: t = ({t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f}) m, rpy = ({rpy[0]:.1f}, {rpy[1]:.1f}, "
          f"{rpy[2]:.1f}) deg")
    print(f"  fitness {out['fitness']:.3f}, inlier RMSE {out['rmse'] * 1000:.2f} mm, "
          f"{out['hypotheses']} hypotheses, {out['seconds'] * 1000:.0f} ms; reference {out['reference']}")
    print(f"  std: rotation ({', '.join(f'{np.degrees(s):.2f}' for s in sd[:3])}) deg, "
          f"translation ({', '.join(f'{s * 1000:.2f}' for s in sd[3:])}) mm")
    if "add" in out:
        print(f"  against the simulator: ADD {out['add'] * 1000:.1f} mm, ADD-S {out['adds'] * 1000:.1f} mm")


def _rpy(R: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_matrix(R).as_euler("xyz", degrees=True)


def _show(path: str, frame, reference, pose: np.ndarray) -> None:
    """The image with the estimated model's silhouette outlined (mesh reference) or its points (model-free)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from affordkb.pose.render import render_depth

    fig, ax = plt.subplots(figsize=(5, 5))
    ax.imshow(frame.rgb if frame.rgb is not None else frame.depth)
    if reference is not None and reference.mesh is not None:
        d = render_depth(reference.mesh.vertices, reference.mesh.faces, pose, frame.intrinsics, frame.extrinsics,
                         frame.shape)
        ax.contour(d > 0, levels=[0.5], colors="lime", linewidths=1.5)
        ax.imshow(np.ma.masked_where(d <= 0, d), alpha=0.35, cmap="autumn")
    elif reference is not None:
        cam = np.linalg.inv(frame.extrinsics)
        p = reference.points @ pose[:3, :3].T + pose[:3, 3]
        p = p @ cam[:3, :3].T + cam[:3, 3]
        k = frame.intrinsics
        ax.scatter(k[0, 0] * p[:, 0] / p[:, 2] + k[0, 2] - 0.5, k[1, 1] * p[:, 1] / p[:, 2] + k[1, 2] - 0.5, s=1,
                   c="lime")
    ax.set_axis_off()
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    print(f"wrote {path}", file=sys.stderr)


def _say(args, text: str) -> None:
    print(text, file=sys.stderr if args.json else sys.stdout, flush=True)


# -- pose-eval and meshes ------------------------------------------------------------------------------
def cmd_pose_eval(args) -> int:
    import dataclasses

    from affordkb.tasks.pose_eval import PAPER, pose_eval_params, pose_table, summary

    params = pose_eval_params()
    if args.frames is not None:
        if args.frames < 2:
            raise LookupError("--frames must be 2 or more")
        params = dataclasses.replace(params, frames=args.frames)
    cats = args.categories.split(",") if args.categories else list(params.categories)
    from affordkb.objects.registry import categories

    unknown = [c for c in cats if c not in categories(fixtures=False)]
    if unknown:
        raise LookupError(f"unknown categories {unknown}; known: {', '.join(categories(fixtures=False))}")
    t0 = time.time()
    rows = pose_table(cats, args.seed, params, progress=lambda i, c: print(
        f"  [{i}/{len(cats)}] {c} ({time.time() - t0:.0f} s)", file=sys.stderr, flush=True))
    if args.json:
        from affordkb.kb.answers_json import dumps

        print(dumps({"rows": rows, "summary": summary(rows), "paper": PAPER}),
              file=getattr(args, "json_out", None) or sys.stdout)
        return 0
    print(f"{'object':12s} {'variant':18s} {'ADD-S AUC':>9s} {'ADD AUC':>8s} {'AR':>6s} {'fps':>6s} {'no pose':>7s}")
    for r in rows:
        print(f"{r['category']:12s} {r['variant']:18s} {r['adds_auc']:9.3f} {r['add_auc']:8.3f} {r['ar']:6.3f} "
              f"{r['fps']:6.1f} {r['no_pose']:7d}")
    print("mean over objects:")
    for s in summary(rows):
        print(f"{'':12s} {s['variant']:18s} {s['adds_auc']:9.3f} {s['add_auc']:8.3f} {s['ar']:6.3f} {s['fps']:6.1f} "
              f"{s['no_pose']:7d}")
    print(f"{'paper':12s} {'Any6D (its sets)':18s} {PAPER['adds_auc']:9.4f} {PAPER['add_auc']:8.3f} "
          f"{PAPER['ar']:6.3f}    (not comparable: other objects, other data)")
    return 0


def cmd_meshes(args) -> int:
    from affordkb.pose.meshes import export_meshes
    from affordkb.sim.builtin import builtin_scene

    layout, _ = builtin_scene(args.scene, args.seed)
    ttl = export_meshes(layout.models, args.out)
    print(f"wrote {len(layout.models)} meshes and {ttl}")
    return 0
