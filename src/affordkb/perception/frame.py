"""An RGB-D frame with camera parameters and, when the source has them, instance and part ids."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

MAX_DEPTH_M = 100.0  # no RGB-D camera sees farther; a larger depth is in the wrong unit (mm) or hostile


class FrameError(ValueError):
    """A frame that cannot be perceived: the message names what is wrong with it."""


class NotPerceived(FrameError):
    """The object a scene graph was asked to centre on (the target, or the object held) is not among those
    perceived in the frame: hidden from this camera, or not there."""

    def __init__(self, name: str, perceived: Iterable[str]) -> None:
        self.name, self.perceived = name, sorted(perceived)
        super().__init__(f"{name!r} is not among the perceived objects: {self.perceived}")


@dataclass(frozen=True)
class RGBDFrame:
    """One camera's view, in OpenCV's camera convention (x right, y down, z along the view).

    Attributes:
        depth: (H, W) metric depth along the optical axis in metres; 0 or inf where nothing was seen.
        intrinsics: 3x3 pinhole matrix.
        extrinsics: 4x4 camera-to-world pose.
        rgb: (H, W, 3) uint8, or None.
        instance_ids: (H, W) int, 0 for background, or None when the source has no segmentation.
        part_ids: (H, W) int, 0 for none, or None.
        instance_names: instance id -> object name (`mug0`).
        part_names: part id -> (object name, part name).
        time: seconds, the time the frame was taken.
    """

    depth: np.ndarray
    intrinsics: np.ndarray
    extrinsics: np.ndarray
    rgb: np.ndarray | None = None
    instance_ids: np.ndarray | None = None
    part_ids: np.ndarray | None = None
    instance_names: dict[int, str] = field(default_factory=dict)
    part_names: dict[int, tuple[str, str]] = field(default_factory=dict)
    time: float = 0.0
    camera: str = ""

    @property
    def shape(self) -> tuple[int, int]:
        return self.depth.shape[:2]

    def validate(self) -> None:
        """Raise FrameError unless every array has the frame's shape and the camera is sane."""
        d = np.asarray(self.depth)
        if d.ndim != 2 or min(d.shape) == 0:
            raise FrameError(f"depth must be an (H, W) array, got shape {d.shape}")
        h, w = d.shape
        if np.isnan(d).any():
            raise FrameError(f"depth has {int(np.isnan(d).sum())} NaN pixels; mark missing depth with 0 or inf")
        if (d < 0).any():
            raise FrameError("depth has negative values")
        far = np.isfinite(d) & (d > MAX_DEPTH_M)
        if far.any():
            raise FrameError(f"depth has {int(far.sum())} pixels beyond {MAX_DEPTH_M:g} m; is it in metres? (mark "
                             "missing depth with 0 or inf)")
        if self.rgb is not None and tuple(self.rgb.shape) != (h, w, 3):
            raise FrameError(f"rgb has shape {tuple(self.rgb.shape)}, the depth is {h}x{w}: expected ({h}, {w}, 3)")
        for name in ("instance_ids", "part_ids"):
            a = getattr(self, name)
            if a is not None and tuple(a.shape) != (h, w):
                raise FrameError(f"{name} has shape {tuple(a.shape)}, the depth is ({h}, {w})")
        k = np.asarray(self.intrinsics, dtype=float)
        if k.shape != (3, 3) or not np.isfinite(k).all() or k[0, 0] < 1 or k[1, 1] < 1:
            raise FrameError(f"intrinsics must be a 3x3 pinhole matrix with focal lengths of 1 px or more, got "
                             f"{k.tolist()}")
        e = np.asarray(self.extrinsics, dtype=float)
        if e.shape != (4, 4) or not np.isfinite(e).all():
            raise FrameError(f"extrinsics must be a finite 4x4 camera-to-world pose, got shape {e.shape}")
        if not np.allclose(e[:3, :3] @ e[:3, :3].T, np.eye(3), atol=1e-4):
            raise FrameError("extrinsics' rotation part is not orthonormal")

    def points(self, mask: np.ndarray | None = None) -> np.ndarray:
        """World-frame points (N, 3) of the masked pixels that have depth."""
        d = self.depth
        h, w = d.shape
        v, u = np.mgrid[0:h, 0:w]
        keep = np.isfinite(d) & (d > 0)
        if mask is not None:
            keep &= mask
        z = d[keep].astype(float)
        k = self.intrinsics
        x = (u[keep] + 0.5 - k[0, 2]) * z / k[0, 0]
        y = (v[keep] + 0.5 - k[1, 2]) * z / k[1, 1]
        p = np.stack([x, y, z], axis=1)
        return p @ self.extrinsics[:3, :3].T + self.extrinsics[:3, 3]

    # ------------------------------------------------------------------ files on disk
    def save(self, path: str | Path) -> None:
        """Write the frame as one .npz file (what `load` reads back, and what a real camera can write)."""
        arrays = {"depth": self.depth, "intrinsics": self.intrinsics, "extrinsics": self.extrinsics,
                  "time": np.array(self.time), "camera": np.array(self.camera)}
        for name in ("rgb", "instance_ids", "part_ids"):
            if getattr(self, name) is not None:
                arrays[name] = getattr(self, name)
        arrays["instance_names"] = np.array([f"{k}={v}" for k, v in self.instance_names.items()])
        arrays["part_names"] = np.array([f"{k}={o}/{p}" for k, (o, p) in self.part_names.items()])
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str | Path) -> RGBDFrame:
        """Read a frame written by `save` (depth, intrinsics and extrinsics are required)."""
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in ("depth", "intrinsics", "extrinsics") if k not in z]
            if missing:
                raise FrameError(f"{path}: missing arrays {missing}")
            inames = dict(_pair(s) for s in z["instance_names"]) if "instance_names" in z else {}
            pnames = {}
            for s in z.get("part_names", []):
                k, v = _pair(s)
                pnames[k] = tuple(v.split("/", 1))
            return cls(depth=z["depth"], intrinsics=z["intrinsics"], extrinsics=z["extrinsics"],
                       rgb=z["rgb"] if "rgb" in z else None,
                       instance_ids=z["instance_ids"] if "instance_ids" in z else None,
                       part_ids=z["part_ids"] if "part_ids" in z else None,
                       instance_names=inames, part_names=pnames,  # type: ignore[arg-type]
                       time=float(z["time"]) if "time" in z else 0.0,
                       camera=str(z["camera"]) if "camera" in z else "")


def _pair(s) -> tuple[int, str]:
    k, v = str(s).split("=", 1)
    return int(k), v
