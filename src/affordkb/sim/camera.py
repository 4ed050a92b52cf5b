"""Offscreen cameras: RGB, metric depth, instance segmentation by object and part, point clouds.

Frames are rendered only when :meth:`Cameras.render` is called (never per control step). Images
are returned top row first (robosuite's buffers are bottom-up), in OpenCV's camera convention:
x right, y down, z along the view; ``extrinsics`` maps camera to world.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from robosuite.utils.camera_utils import (
    get_camera_extrinsic_matrix,
    get_camera_intrinsic_matrix,
    get_real_depth_map,
)

from affordkb.sim.depth_noise import DepthNoise


@dataclass(frozen=True)
class Frame:
    """One camera's view.

    Attributes:
        camera: Camera name.
        rgb: (H, W, 3) uint8, or None if not asked for.
        depth: (H, W) float32 metric depth along the optical axis (m), or None.
        object_ids: (H, W) int32, 0 for background, robot and table; see ``object_names``.
        part_ids: (H, W) int32, 0 for background; see ``part_names``.
        intrinsics: 3x3 pinhole matrix.
        extrinsics: 4x4 camera-to-world pose (OpenCV axes).
        object_names: object id -> object name.
        part_names: part id -> (object name, part name).
    """

    camera: str
    rgb: np.ndarray | None
    depth: np.ndarray | None
    object_ids: np.ndarray | None
    part_ids: np.ndarray | None
    intrinsics: np.ndarray
    extrinsics: np.ndarray
    object_names: dict[int, str] = field(default_factory=dict)
    part_names: dict[int, tuple[str, str]] = field(default_factory=dict)

    def object_mask(self, name: str) -> np.ndarray:
        oid = next((i for i, n in self.object_names.items() if n == name), None)
        if oid is None:
            raise KeyError(f"no object {name!r}; objects: {sorted(self.object_names.values())}")
        return self.object_ids == oid

    def part_mask(self, obj: str, part: str) -> np.ndarray:
        pid = next((i for i, n in self.part_names.items() if n == (obj, part)), None)
        if pid is None:
            raise KeyError(f"no part {obj}/{part}")
        return self.part_ids == pid

    def points_camera(self, mask: np.ndarray | None = None) -> np.ndarray:
        """Back-projected points (N, 3) in the camera frame for the masked pixels with finite depth."""
        if self.depth is None:
            raise ValueError("frame rendered without depth")
        h, w = self.depth.shape
        v, u = np.mgrid[0:h, 0:w]
        keep = np.isfinite(self.depth) & (self.depth > 0)
        if mask is not None:
            keep &= mask
        z = self.depth[keep].astype(float)
        k = self.intrinsics
        # Pixel centres sit at +0.5 of the integer index.
        x = (u[keep] + 0.5 - k[0, 2]) * z / k[0, 0]
        y = (v[keep] + 0.5 - k[1, 2]) * z / k[1, 1]
        return np.stack([x, y, z], axis=1)

    def point_cloud(self, mask: np.ndarray | None = None) -> np.ndarray:
        """World-frame points (N, 3) of the masked pixels (all pixels with depth by default)."""
        p = self.points_camera(mask)
        return p @ self.extrinsics[:3, :3].T + self.extrinsics[:3, 3]


class Cameras:
    """Renders frames from the environment's cameras on demand.

    Args:
        env: An :class:`~affordkb.sim.env.AffordEnv` built with an offscreen renderer.
        width, height: Image size (at most the model's offscreen buffer, 640 x 480 by default).
        fast: Turn off shadows and reflections (they dominate offscreen cost on the CPU).
        depth_noise: A sensor noise model every rendered depth image goes through (None: exact depth). The
            segmentation stays the true surface's labels.
        seed: Seeds the cameras' own Generator, which draws the depth noise: one seed, one sequence of images.
    """

    def __init__(self, env, width: int = 256, height: int = 256, fast: bool = False,
                 depth_noise: DepthNoise | None = None, seed: int | None = None):
        self.env = env
        self.width, self.height = width, height
        self.fast = fast
        self.depth_noise = depth_noise
        self.rng = np.random.default_rng(seed)
        if env.sim._render_context_offscreen is None:
            raise RuntimeError("the environment has no offscreen renderer (has_offscreen_renderer=False)")

    @property
    def names(self) -> list[str]:
        m = self.env.sim.model
        return [m.camera_id2name(i) for i in range(m.ncam)]

    def _context(self):
        ctx = self.env.sim._render_context_offscreen
        # robosuite makes an offscreen context current only when it creates it, and renders into whichever
        # is current: with two environments in one process, rendering the first after building the second
        # reads an unrendered buffer (depth of 1e24). Make ours current every time.
        ctx.gl_ctx.make_current()
        on = 0 if self.fast else 1
        ctx.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = on
        ctx.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = on
        return ctx

    def render(self, camera: str = "agentview", *, rgb: bool = True, depth: bool = True,
               segmentation: bool = True) -> Frame:
        """Renders the asked-for images from one camera."""
        sim = self.env.sim
        if camera not in self.names:
            raise KeyError(f"unknown camera {camera!r}; cameras: {self.names}")
        w, h = self.width, self.height
        self._context()
        img = dep = obj_ids = part_ids = None
        if rgb or depth:
            out = sim.render(width=w, height=h, camera_name=camera, depth=depth)
            if depth and not _normalised(out[1]):
                # An unrendered buffer (seen once in a long test session): render again into our context.
                self._context()
                out = sim.render(width=w, height=h, camera_name=camera, depth=depth)
                if not _normalised(out[1]):
                    raise RuntimeError(f"the offscreen renderer returned no depth image for {camera!r}")
            if depth:
                img, raw = out
                dep = np.flipud(get_real_depth_map(sim, raw)).astype(np.float32)
                if dep.ndim == 3:
                    dep = dep[..., 0]
                if self.depth_noise is not None:
                    dep = self.depth_noise.apply(dep, self.rng)
            else:
                img = out
            img = np.ascontiguousarray(np.flipud(img)) if rgb else None
        if segmentation:
            seg = np.flipud(sim.render(width=w, height=h, camera_name=camera, segmentation=True))
            # Each pixel holds (object type, object id); keep geoms and map them to our ids.
            is_geom = seg[..., 0] == int(mujoco.mjtObj.mjOBJ_GEOM)
            gid = np.where(is_geom, seg[..., 1], -1)
            gid = np.where((gid >= 0) & (gid < len(self.env.geom_to_object) - 1), gid, len(self.env.geom_to_object) - 1)
            obj_ids = self.env.geom_to_object[gid]
            part_ids = self.env.geom_to_part[gid]
        return Frame(
            camera=camera,
            rgb=img,
            depth=dep,
            object_ids=obj_ids,
            part_ids=part_ids,
            intrinsics=get_camera_intrinsic_matrix(sim, camera, h, w),
            extrinsics=get_camera_extrinsic_matrix(sim, camera),
            object_names={i: n for n, i in self.env.object_ids.items()},
            part_names={i: k for k, i in self.env.part_ids.items()},
        )


def _normalised(raw: np.ndarray) -> bool:
    """MuJoCo's depth buffer holds values in [0, 1]; anything else was never rendered."""
    return bool(np.all(np.isfinite(raw)) and raw.min() >= 0.0 and raw.max() <= 1.0)
