"""The simulator's detector: masks from the segmentation buffer, names from the scene."""

from __future__ import annotations

import re

import numpy as np

from affordkb.perception.detectors.base import Detection, register
from affordkb.perception.frame import FrameError, RGBDFrame

_TRAILING_INDEX = re.compile(r"_?\d+$")


@register("sim")
class SimDetector:
    """Reads instance and part ids from the frame; needs a frame with segmentation."""

    name = "sim"

    def __init__(self, min_pixels: int = 20) -> None:
        self.min_pixels = min_pixels  # fewer visible pixels than this is not a detection

    def detect(self, frame: RGBDFrame, prompts: list[str] | None = None) -> list[Detection]:
        if frame.instance_ids is None:
            raise FrameError("the sim detector needs a frame with instance_ids (segmentation)")
        out = []
        ids, counts = np.unique(frame.instance_ids, return_counts=True)
        for oid, n in zip(ids, counts):
            if oid == 0 or n < self.min_pixels:
                continue
            name = frame.instance_names.get(int(oid))
            if name is None:
                raise FrameError(f"instance id {int(oid)} has no name in instance_names")
            mask = frame.instance_ids == oid
            parts = {}
            if frame.part_ids is not None:
                for pid, (obj, part) in frame.part_names.items():
                    if obj == name:
                        pm = frame.part_ids == pid
                        if pm.sum() >= self.min_pixels // 4 + 1:
                            parts[part] = pm
            out.append(Detection(label=label_of(name), mask=mask, score=1.0, name=name, parts=parts))
        return out


def label_of(name: str) -> str:
    """`wine_bottle0` -> `wine bottle`: the words a grounding model reads."""
    return _TRAILING_INDEX.sub("", name).replace("_", " ").strip()
