"""The paper's Table II on our data: pose accuracy (ADD-S, ADD, AR) and speed over rendered RGB-D sequences.

Each sequence is one object, the target of a cluttered scene (neighbours hide parts of it in some frames), seen by
a camera that swings about it while the object slides and turns; depth and masks carry the sensor's noise
models. The sequence is rendered once and every variant runs on the same frames: the full stage (model-based,
automatic anchors, tracking), without tracking (every frame from scratch), with anchors cut from the true masks,
and model-free (the reference fused from the anchors). The simulator's poses are the judge's ground truth only;
the estimators see the frames, and the model-based reference is a mesh file exported once from the object model.

Model-free poses are relative: the reference's frame is the first view's, so they are scored on the motion since
that frame (the first frame's error is zero by construction).
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from affordkb.params_file import load
from affordkb.perception.frame import RGBDFrame
from affordkb.perception.sources import frame_from_sim
from affordkb.pose import metrics
from affordkb.pose.meshes import export_meshes
from affordkb.pose.object_tracker import ObjectTracker
from affordkb.pose.reference import MeshRegistry, from_mesh
from affordkb.pose.render import render_depth

PARAMS_FILE = Path(__file__).with_name("pose_eval.json")
# The paper's Table II (Any6D sets, which are not available offline): printed beside ours, not compared.
PAPER = {"adds_auc": 0.9997, "add_auc": 0.445, "ar": 0.432}


@dataclass(frozen=True)
class PoseEvalParams:
    """tasks/pose_eval.json; its "_why" says what each is for."""

    categories: tuple[str, ...]
    occluders: int
    frames: int
    size: int
    camera_arc_deg: float
    object_shift_m: float
    object_turn_deg: float
    frame_dt_s: float
    depth_noise: bool
    segmentation_noise: bool


@lru_cache(maxsize=1)
def pose_eval_params() -> PoseEvalParams:
    return load(PoseEvalParams, PARAMS_FILE)


@dataclass(frozen=True)
class Variant:
    name: str
    model_based: bool = True
    auto_anchors: bool = True
    tracking: bool = True


VARIANTS = (Variant("full"), Variant("no tracking", tracking=False), Variant("true-mask anchors", auto_anchors=False),
            Variant("model-free", model_based=False))


@dataclass
class SeqFrame:
    frame: RGBDFrame
    detection: tuple[np.ndarray, tuple[int, int, int, int]] | None  # the detector's mask and box; None: missed
    truth_mask: np.ndarray
    pose: np.ndarray  # the simulator's T_world_object: the judge's


@dataclass
class Sequence:
    category: str
    name: str
    mesh: Path
    symmetry: str
    frames: list[SeqFrame] = field(default_factory=list)


@dataclass
class Scores:
    """One variant on one sequence: per-frame errors (inf where no pose was given) and AR per frame."""

    category: str
    variant: str
    add: list[float] = field(default_factory=list)
    adds: list[float] = field(default_factory=list)
    ar: list[dict[str, float]] = field(default_factory=list)
    seconds: list[float] = field(default_factory=list)
    statuses: list[str] = field(default_factory=list)

    def row(self) -> dict:
        lost = sum(1 for e in self.adds if not np.isfinite(e))
        return {"category": self.category, "variant": self.variant, "frames": len(self.adds),
                "adds_auc": metrics.auc(self.adds), "add_auc": metrics.auc(self.add),
                "ar": metrics.ar_mean(self.ar)["ar"] if self.ar else 0.0,
                "fps": len(self.seconds) / max(sum(self.seconds), 1e-9), "no_pose": lost}


def render_sequence(category: str, seed: int, params: PoseEvalParams, mesh_dir: Path) -> Sequence:
    """Render one object's sequence (see the module); its mesh is exported into ``mesh_dir``."""
    from affordkb.kb.store import knowledge_graph
    from affordkb.perception.detectors.sim import SegmentationNoise, SimDetector
    from affordkb.sim.camera import Cameras
    from affordkb.sim.depth_noise import DepthNoise
    from affordkb.sim.env import make_env
    from affordkb.sim.scene import clutter_scene

    layout = clutter_scene(category, seed=seed, count=params.occluders)
    name = layout.names[0]
    registry = export_meshes([layout.model(name)], mesh_dir / f"{category}-{seed}")
    reg = MeshRegistry(knowledge_graph(), [registry])
    from affordkb.kb.namespace import AKB

    seq = Sequence(category, name, reg.mesh_for(name, None), reg.symmetry(AKB[category]))
    env = make_env(layout)
    try:
        env.settle()
        cams = Cameras(env, params.size, params.size,
                       depth_noise=DepthNoise.from_settings() if params.depth_noise else None, seed=seed)
        detector = SimDetector(noise=SegmentationNoise.from_settings() if params.segmentation_noise else None,
                               seed=seed)
        model, data = env.sim.model, env.sim.data
        cam = model.camera_name2id("agentview")
        cam_pos0, cam_quat0 = np.array(model.cam_pos[cam]), np.array(model.cam_quat[cam])
        joint = env.objects[name].free_joint
        q0 = np.array(data.get_joint_qpos(joint))
        centre = q0[:3]
        for k in range(params.frames):
            s = k / max(params.frames - 1, 1)
            yaw = Rotation.from_euler("z", (s - 0.5) * params.camera_arc_deg, degrees=True)
            model.cam_pos[cam] = centre + yaw.apply(cam_pos0 - centre)
            model.cam_quat[cam] = _wxyz(yaw * _from_wxyz(cam_quat0))
            q = q0.copy()
            q[1] += s * params.object_shift_m
            q[3:7] = _wxyz(Rotation.from_euler("z", s * params.object_turn_deg, degrees=True) * _from_wxyz(q0[3:7]))
            data.set_joint_qpos(joint, q)
            data.set_joint_qvel(joint, np.zeros(6))
            env.sim.forward()
            frame = frame_from_sim(cams.render("agentview"), time=k * params.frame_dt_s)
            oid = next(i for i, n in frame.instance_names.items() if n == name)
            det = next((d for d in detector.detect(frame) if d.name == name), None)
            seq.frames.append(SeqFrame(frame, None if det is None else (det.mask, det.box),
                                       frame.instance_ids == oid, env.object_pose_matrix(name)))
    finally:
        env.close()
    return seq


def score(seq: Sequence, variant: Variant) -> Scores:
    """Run one variant over a sequence and score each frame against the simulator's poses."""
    out = Scores(seq.category, variant.name)
    reference = from_mesh(seq.mesh, seq.symmetry)
    mesh = trimesh.load(seq.mesh, force="mesh", process=False)
    pts = reference.points[:: max(1, len(reference.points) // 1000)]
    diameter = reference.diameter
    tracker = ObjectTracker(seq.name, reference if variant.model_based else None, symmetry=seq.symmetry,
                            filter=variant.tracking)
    anchor_to_object = np.eye(4)  # model-free: the reference frame in the object's (fixed once the first view is)
    for k, sf in enumerate(seq.frames):
        det = sf.detection if variant.auto_anchors else (sf.truth_mask, None)
        t0 = time.perf_counter()
        if det is None:
            pose = tracker.predict(sf.frame.time)
            out.statuses.append("missed")
        else:
            obs = tracker.observe(sf.frame, det[0], det[1])
            pose = tracker.pose if variant.tracking else (obs.estimate.pose if obs.estimate is not None else None)
            out.statuses.append(obs.status)
        out.seconds.append(time.perf_counter() - t0)
        if not variant.model_based and k == 0 and pose is not None:
            anchor_to_object = np.linalg.inv(sf.pose) @ pose
        if pose is None:
            out.add.append(np.inf)
            out.adds.append(np.inf)
            out.ar.append({"ar_vsd": 0.0, "ar_mssd": 0.0, "ar_mspd": 0.0, "ar": 0.0})
            continue
        est = pose @ np.linalg.inv(anchor_to_object)  # the object frame's pose (model-free: through the first view)
        out.add.append(metrics.add(est[:3, :3], est[:3, 3], sf.pose[:3, :3], sf.pose[:3, 3], pts))
        out.adds.append(metrics.adds(est[:3, :3], est[:3, 3], sf.pose[:3, :3], sf.pose[:3, 3], pts))
        out.ar.append(_ar(sf.frame, mesh, pts, est, sf.pose, seq.symmetry, diameter))
    return out


def _ar(frame: RGBDFrame, mesh, pts, est: np.ndarray, gt: np.ndarray, symmetry: str, diameter: float) -> dict:
    cam_inv = np.linalg.inv(frame.extrinsics)
    e, g = cam_inv @ est, cam_inv @ gt
    syms = metrics.symmetries(symmetry)
    d_est = render_depth(mesh.vertices, mesh.faces, est, frame.intrinsics, frame.extrinsics, frame.shape)
    d_gt = render_depth(mesh.vertices, mesh.faces, gt, frame.intrinsics, frame.extrinsics, frame.shape)
    vsd = metrics.vsd(d_est, d_gt, np.asarray(frame.depth, dtype=float), diameter, K=frame.intrinsics)
    mssd = metrics.mssd(e[:3, :3], e[:3, 3], g[:3, :3], g[:3, 3], pts, syms)
    mspd = metrics.mspd(e[:3, :3], e[:3, 3], g[:3, :3], g[:3, 3], pts, frame.intrinsics, syms)
    return metrics.ar(vsd, mssd, mspd, diameter, frame.shape[1])


def pose_table(categories: list[str] | None = None, seed: int = 0, params: PoseEvalParams | None = None,
               variants=VARIANTS, progress=None) -> list[dict]:
    """Every variant on every category's sequence: one row each (see :meth:`Scores.row`)."""
    params = params or pose_eval_params()
    rows = []
    with tempfile.TemporaryDirectory(prefix="affordkb-meshes-") as tmp:
        for i, cat in enumerate(categories or params.categories):
            seq = render_sequence(cat, seed, params, Path(tmp))
            for v in variants:
                rows.append(score(seq, v).row())
            if progress:
                progress(i + 1, cat)
    return rows


def summary(rows: list[dict]) -> list[dict]:
    """The mean of each variant over the objects (AUCs and AR averaged per object, as Table II does)."""
    out = []
    for name in dict.fromkeys(r["variant"] for r in rows):
        rs = [r for r in rows if r["variant"] == name]
        out.append({"variant": name, "objects": len(rs),
                    **{k: float(np.mean([r[k] for r in rs])) for k in ("adds_auc", "add_auc", "ar", "fps")},
                    "no_pose": int(sum(r["no_pose"] for r in rs))})
    return out


def _from_wxyz(q) -> Rotation:
    return Rotation.from_quat([q[1], q[2], q[3], q[0]])


def _wxyz(r: Rotation) -> np.ndarray:
    x, y, z, w = r.as_quat()
    return np.array([w, x, y, z])
