"""Where frames come from: the simulator's cameras, or .npz files on disk (RGBDFrame.load)."""

from __future__ import annotations

from affordkb.perception.frame import RGBDFrame


def frame_from_sim(frame, time: float = 0.0) -> RGBDFrame:
    """An RGBDFrame from a rendered affordkb.sim.camera.Frame (same conventions, ids and names)."""
    if frame.depth is None:
        raise ValueError("render the sim frame with depth=True to perceive it")
    return RGBDFrame(depth=frame.depth, intrinsics=frame.intrinsics, extrinsics=frame.extrinsics, rgb=frame.rgb,
                     instance_ids=frame.object_ids, part_ids=frame.part_ids, instance_names=dict(frame.object_names),
                     part_names=dict(frame.part_names), time=time, camera=frame.camera)
