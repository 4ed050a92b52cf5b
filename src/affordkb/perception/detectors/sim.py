"""The simulator's detector: masks from the segmentation buffer, names from the scene, and, when asked for, the
errors a learned detector makes (:class:`SegmentationNoise`)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from affordkb.params_file import load
from affordkb.perception.detectors.base import Detection, register
from affordkb.perception.frame import FrameError, RGBDFrame

_TRAILING_INDEX = re.compile(r"_?\d+$")
NOISE_FILE = Path(__file__).with_name("sim_noise.json")


@dataclass(frozen=True)
class SegmentationNoise:
    """What a learned detector gets wrong that the segmentation buffer gets right: mask boundaries a few pixels
    off, slivers of parts lost, objects missed, scores below 1. The settings are data (``sim_noise.json`` says
    what each is for); every draw comes from the Generator passed in, so a seed fixes the detections."""

    erode_px_max: int
    dilate_px_max: int
    drop_parts_below_px: int
    miss_probability: float
    score_range: tuple[float, float]

    def __post_init__(self) -> None:
        lo, hi = self.score_range
        if min(self.erode_px_max, self.dilate_px_max, self.drop_parts_below_px) < 0:
            raise ValueError(f"pixel counts must not be negative: {self}")
        if not 0 <= self.miss_probability <= 1 or not 0 <= lo <= hi <= 1:
            raise ValueError(f"miss_probability and score_range must lie in [0, 1] (score_range ascending): {self}")

    @classmethod
    def from_settings(cls, path: Path | str = NOISE_FILE) -> SegmentationNoise:
        """The packaged settings (``sim_noise.json``), or another file's; ParamsError names a bad key."""
        return load(cls, path)

    def perturb(self, det: Detection, rng: np.random.Generator) -> Detection | None:
        """``det`` as a learned detector might have reported it, or None when it misses the object."""
        if rng.random() < self.miss_probability:
            return None
        mask = self.morph(det.mask, rng)
        parts = {}
        for part, pm in det.parts.items():
            pm = self.morph(pm, rng) & mask  # a part lies within its object, as the detector sees the object
            if pm.sum() >= self.drop_parts_below_px:
                parts[part] = pm
        return Detection(label=det.label, mask=mask, score=float(rng.uniform(*self.score_range)), name=det.name,
                         parts=parts)

    def morph(self, mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``mask`` eroded or dilated by a random whole number of 4-connected pixels within the settings."""
        # Imported here: the noise-free detector needs none of scipy.
        from scipy.ndimage import binary_dilation, binary_erosion

        k = int(rng.integers(-self.erode_px_max, self.dilate_px_max + 1))
        if k < 0:
            return binary_erosion(mask, iterations=-k)
        if k > 0:
            return binary_dilation(mask, iterations=k)
        return mask.copy()  # (iterations=0 would mean "until nothing changes" to scipy)


@register("sim")
class SimDetector:
    """Reads instance and part ids from the frame; needs a frame with segmentation.

    Args:
        min_pixels: Fewer visible pixels than this is not a detection (nor, with noise, a mask that small).
        noise: The errors of a learned detector to make (None: the segmentation's exact masks, score 1).
        seed: Seeds the detector's own Generator, which draws the noise: one seed, one sequence of detections.
        anonymous: Report what a detector knows, a label and masks, not which instance it is (the frame's
            names); the robot then tells its objects apart itself (perception.association). A perceived run's
            detector is anonymous; the oracle's names its detections.
        labels: The label of an instance by its name, where it is not the name's words (LIBERO's
            ``akita_black_bowl_1`` is a "bowl"); other names give their words (:func:`label_of`).
    """

    name = "sim"

    def __init__(self, min_pixels: int = 20, noise: SegmentationNoise | None = None, seed: int | None = None,
                 anonymous: bool = False, labels: dict[str, str] | None = None) -> None:
        self.labels = dict(labels or {})
        self.min_pixels = min_pixels
        self.noise = noise
        self.rng = np.random.default_rng(seed)
        self.anonymous = anonymous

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
            det = Detection(label=self.labels.get(name) or label_of(name), mask=mask, score=1.0,
                            name=None if self.anonymous else name,
                            parts=parts)
            if self.noise is not None:
                det = self.noise.perturb(det, self.rng)
                if det is None or det.mask.sum() < self.min_pixels:
                    continue
            out.append(det)
        if self.anonymous:
            # In an order of their own, not the segmentation's ids (which would say which is which).
            out = [out[i] for i in self.rng.permutation(len(out))]
        return out


def label_of(name: str) -> str:
    """`wine_bottle0` -> `wine bottle`: the words a grounding model reads."""
    return _TRAILING_INDEX.sub("", name).replace("_", " ").strip()
