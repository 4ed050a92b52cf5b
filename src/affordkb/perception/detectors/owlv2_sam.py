"""Open-vocabulary detection: OWLv2 finds boxes for text prompts, SAM turns each box into a mask.

Both models are read from local directories only (`from_pretrained(path, local_files_only=True)`), never
fetched from a hub: pass the paths or set AFFORDKB_OWLV2 and AFFORDKB_SAM. Any directory written by
`save_pretrained` works, e.g. a copy of google/owlv2-base-patch16-ensemble and facebook/sam-vit-base.
"""

from __future__ import annotations

import logging
import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from affordkb.perception.detectors.base import BackendUnavailable, Detection, register
from affordkb.perception.frame import FrameError, RGBDFrame
from affordkb.perception.local_models import load_pretrained
from affordkb.perception.local_models import local_model_dir as _local_model_dir

log = logging.getLogger(__name__)

OWLV2_ENV = "AFFORDKB_OWLV2"
SAM_ENV = "AFFORDKB_SAM"

# OWLv2's sigmoid scores for real objects mostly lie in 0.1-0.5; 0.1 is the cut-off the OWLv2 release and
# transformers' post-processing use, low enough to keep small table-top objects. Detections score above it.
SCORE_THRESHOLD = 0.1
# OWLv2 predicts one box per image patch and does no suppression itself: boxes of the same prompt that
# overlap more than this are one object seen twice.
NMS_IOU = 0.5

def local_model_dir(path: str | os.PathLike | None, env: str, what: str) -> Path:
    """The directory of a saved model: `path`, else the env variable; BackendUnavailable says what is missing."""
    return _local_model_dir(path, env, what, BackendUnavailable)


@lru_cache(maxsize=2)
def _load(owlv2_dir: Path, sam_dir: Path, device: str) -> tuple[Any, Any, Any, Any]:
    """OWLv2 and SAM with their processors, loaded once per (paths, device) however many detectors use them."""
    owl, owl_proc = load_pretrained("Owlv2ForObjectDetection", "Owlv2Processor", owlv2_dir, device, "OWLv2",
                                    BackendUnavailable)
    sam, sam_proc = load_pretrained("SamModel", "SamProcessor", sam_dir, device, "SAM", BackendUnavailable)
    return owl, owl_proc, sam, sam_proc


@register("owlv2")
class Owlv2SamDetector:
    """OWLv2 boxes for the prompts, a SAM mask prompted by each box. Labels are the prompt texts, scores OWLv2's."""

    name = "owlv2"

    def __init__(self, owlv2_path: str | os.PathLike | None = None, sam_path: str | os.PathLike | None = None,
                 score_threshold: float | None = None, device: str = "cpu") -> None:
        owlv2_dir = local_model_dir(owlv2_path, OWLV2_ENV, "OWLv2")
        sam_dir = local_model_dir(sam_path, SAM_ENV, "SAM")
        self.score_threshold = SCORE_THRESHOLD if score_threshold is None else float(score_threshold)
        if not 0.0 <= self.score_threshold <= 1.0:
            raise ValueError(f"score_threshold must be in [0, 1], got {self.score_threshold}")
        self.device = device
        self._owl, self._owl_proc, self._sam, self._sam_proc = _load(owlv2_dir, sam_dir, device)

    def detect(self, frame: RGBDFrame, prompts: list[str] | None = None) -> list[Detection]:
        prompts = _clean_prompts(prompts)
        if frame.rgb is None:
            raise FrameError("the owlv2 detector needs a frame with rgb")
        h, w = frame.shape
        if tuple(frame.rgb.shape) != (h, w, 3):
            raise FrameError(f"rgb has shape {tuple(frame.rgb.shape)}, the depth is {h}x{w}: expected ({h}, {w}, 3)")
        rgb = np.ascontiguousarray(frame.rgb, dtype=np.uint8)
        boxes, scores, labels = self._boxes(rgb, prompts)
        if len(boxes) == 0:
            return []
        masks = self._masks(rgb, boxes)
        out = []
        for box, score, label, mask in zip(boxes, scores, labels, masks):
            if not mask.any():  # no pixels, nothing to place in 3-D: the scene graph rejects empty masks
                log.debug("owlv2: SAM gave an empty mask for %r in box %s; dropped", prompts[label], box)
                continue
            out.append(Detection(label=prompts[label], mask=mask, score=float(score),
                                 box=tuple(int(v) for v in box)))  # type: ignore[arg-type]
        return out

    def _boxes(self, rgb: np.ndarray, prompts: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel boxes (N, 4) int, scores (N,) and prompt indices (N,), best first, after per-prompt NMS."""
        import torch

        h, w = rgb.shape[:2]
        # truncation: OWLv2 reads at most 16 tokens a query; a longer prompt would overrun its position table
        inputs = self._owl_proc(text=[prompts], images=rgb, truncation=True, return_tensors="pt").to(self.device)
        with torch.inference_mode():
            outputs = self._owl(**inputs)
        # post-processing builds its scale factors on the CPU, so bring the outputs there first
        outputs.logits = outputs.logits.cpu()
        outputs.pred_boxes = outputs.pred_boxes.cpu()
        res = self._owl_proc.post_process_grounded_object_detection(
            outputs, threshold=self.score_threshold, target_sizes=[(h, w)])[0]
        scores = res["scores"].numpy().astype(float)
        labels = res["labels"].numpy().astype(int)
        boxes, inside = _pixel_boxes(res["boxes"].numpy(), h, w)
        boxes, scores, labels = boxes[inside], scores[inside], labels[inside]
        keep = _nms(boxes, scores, labels, NMS_IOU)
        return boxes[keep], scores[keep], labels[keep]

    def _masks(self, rgb: np.ndarray, boxes: np.ndarray) -> np.ndarray:
        """One (H, W) bool mask per box, SAM's single best mask for that box prompt."""
        import torch

        inputs = self._sam_proc(images=rgb, input_boxes=[boxes.astype(float).tolist()], return_tensors="pt")
        with torch.inference_mode():
            # one mask per box: a box is an unambiguous prompt, so SAM's multi-mask output is not needed
            outputs = self._sam(pixel_values=inputs["pixel_values"].to(self.device),
                                input_boxes=inputs["input_boxes"].to(self.device, torch.float32),
                                multimask_output=False)
        masks = self._sam_proc.post_process_masks(outputs.pred_masks.cpu(), inputs["original_sizes"],
                                                  inputs["reshaped_input_sizes"])[0]  # (N, 1, H, W) bool
        return masks[:, 0].numpy().astype(bool)


def _clean_prompts(prompts: list[str] | None) -> list[str]:
    if prompts is None or isinstance(prompts, str) or len(prompts) == 0:
        raise ValueError("the owlv2 detector is open-vocabulary: pass prompts, a list of labels to look for "
                         "(e.g. ['mug', 'kitchen knife'])")
    cleaned = [" ".join(str(p).split()) for p in prompts]
    if not all(cleaned):
        raise ValueError(f"prompts must be non-empty strings, got {prompts!r}")
    return list(dict.fromkeys(cleaned))  # a repeated prompt would only split its scores between two queries


def _pixel_boxes(boxes: np.ndarray, h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Float corner boxes as integer (x0, y0, x1, y1) clipped to the image, and which of them overlap it.

    OWLv2 sees the image padded to a square, so a box can run past the shorter side or lie wholly on the
    padding; the latter (and zero-area boxes) mark nothing in the frame and are not kept.
    """
    b = np.asarray(boxes, dtype=float).reshape(-1, 4)
    x0, x1 = np.clip(b[:, 0], 0, w), np.clip(b[:, 2], 0, w)
    y0, y1 = np.clip(b[:, 1], 0, h), np.clip(b[:, 3], 0, h)
    inside = (x1 > x0) & (y1 > y0)
    # round outwards: a box covering any part of a pixel includes it
    out = np.stack([np.floor(x0), np.floor(y0), np.ceil(x1), np.ceil(y1)], axis=1).astype(int)
    return out, inside


def _nms(boxes: np.ndarray, scores: np.ndarray, labels: np.ndarray, iou: float) -> np.ndarray:
    """Indices of the boxes greedy per-label non-maximum suppression keeps, best score first."""
    order = np.argsort(-scores, kind="stable")
    area = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    kept: list[int] = []
    for i in order:
        same = [k for k in kept if labels[k] == labels[i]]
        if same:
            s = np.array(same)
            ix = np.clip(np.minimum(boxes[s, 2], boxes[i, 2]) - np.maximum(boxes[s, 0], boxes[i, 0]), 0, None)
            iy = np.clip(np.minimum(boxes[s, 3], boxes[i, 3]) - np.maximum(boxes[s, 1], boxes[i, 1]), 0, None)
            inter = ix * iy
            if (inter / (area[s] + area[i] - inter) > iou).any():
                continue
        kept.append(int(i))
    return np.array(kept, dtype=int)
