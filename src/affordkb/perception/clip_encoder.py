"""CLIP embeddings of an object's image crop (phi_v) and of affordance texts (phi_t), and their similarities.

The model is read from a local directory only (`from_pretrained(path, local_files_only=True)`), never
fetched from a hub: pass the path or set AFFORDKB_CLIP, e.g. to a copy of openai/clip-vit-base-patch32.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from affordkb.perception.frame import FrameError, RGBDFrame
from affordkb.perception.local_models import load_pretrained, local_model_dir

CLIP_ENV = "AFFORDKB_CLIP"

# Each side of a detection box moves out by this fraction of the box's width (height): CLIP was trained on
# whole photos and recognises an object better with a little of its surroundings than cut at its outline.
CROP_MARGIN = 0.10


class ClipUnavailable(RuntimeError):
    """CLIP cannot run here: no weights on disk at the given path, or torch/transformers not installed."""


def crop_box(rgb: np.ndarray, box: tuple[int, int, int, int], margin: float = CROP_MARGIN) -> np.ndarray:
    """The (h, w, 3) crop of `rgb` inside box (x0, y0, x1, y1), each side moved out by `margin` of its size."""
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise FrameError(f"rgb must be an (H, W, 3) array, got shape {tuple(rgb.shape)}")
    h, w = rgb.shape[:2]
    x0, y0, x1, y1 = (float(v) for v in box)
    if x1 <= x0 or y1 <= y0:
        raise ValueError(f"box {tuple(box)} is empty: expected x0 < x1 and y0 < y1")
    dx, dy = margin * (x1 - x0), margin * (y1 - y0)
    cx0, cy0 = max(0, int(np.floor(x0 - dx))), max(0, int(np.floor(y0 - dy)))
    cx1, cy1 = min(w, int(np.ceil(x1 + dx))), min(h, int(np.ceil(y1 + dy)))
    if cx1 <= cx0 or cy1 <= cy0:
        raise ValueError(f"box {tuple(box)} lies outside the {h}x{w} image")
    return rgb[cy0:cy1, cx0:cx1]


def _local_model_dir(path: str | os.PathLike | None) -> Path:
    return local_model_dir(path, CLIP_ENV, "CLIP", ClipUnavailable)


@lru_cache(maxsize=2)
def _load(model_dir: Path, device: str) -> tuple[Any, Any]:
    """CLIP and its processor, loaded once per (path, device) however many encoders use them."""
    return load_pretrained("CLIPModel", "CLIPProcessor", model_dir, device, "the CLIP encoder", ClipUnavailable)


def _pooled(out: Any) -> Any:
    # transformers 5 returns a ModelOutput whose pooler_output is the projected embedding; 4.x a bare tensor
    return out.pooler_output if hasattr(out, "pooler_output") else out


class ClipAffordanceEncoder:
    """phi_v of object crops and phi_t of texts in CLIP's joint space, as unit vectors."""

    def __init__(self, path: str | os.PathLike | None = None, device: str = "cpu") -> None:
        self.path = _local_model_dir(path)
        self.device = device
        self._model, self._proc = _load(self.path, device)
        self._text_cache: dict[str, np.ndarray] = {}  # affordance phrases repeat every frame; embed each once

    @property
    def dim(self) -> int:
        return int(self._model.config.projection_dim)

    def crop(self, frame: RGBDFrame, box: tuple[int, int, int, int] | None) -> np.ndarray:
        """The object's image crop: frame.rgb inside its box, widened by CROP_MARGIN on every side."""
        if frame.rgb is None:
            raise FrameError("the CLIP encoder needs a frame with rgb")
        if box is None:
            raise ValueError("the detection has no box to crop (its mask is empty)")
        return crop_box(frame.rgb, box)

    def phi_v(self, crop_rgb: np.ndarray) -> np.ndarray:
        """(D,) unit embedding of an (h, w, 3) uint8 image crop."""
        import torch

        crop_rgb = np.asarray(crop_rgb)
        if crop_rgb.ndim != 3 or crop_rgb.shape[2] != 3 or min(crop_rgb.shape[:2]) == 0:
            raise ValueError(f"crop must be a non-empty (h, w, 3) image, got shape {tuple(crop_rgb.shape)}")
        inputs = self._proc(images=np.ascontiguousarray(crop_rgb, dtype=np.uint8), return_tensors="pt")
        with torch.inference_mode():
            v = _pooled(self._model.get_image_features(pixel_values=inputs["pixel_values"].to(self.device)))
        return _unit(v.cpu().numpy().astype(float))[0]

    def phi_t(self, texts: list[str]) -> np.ndarray:
        """(N, D) unit embeddings of the texts, in their order."""
        import torch

        if isinstance(texts, str) or not all(isinstance(t, str) and t.strip() for t in texts):
            raise ValueError(f"texts must be a list of non-empty strings, got {texts!r}")
        new = [t for t in dict.fromkeys(texts) if t not in self._text_cache]
        if new:
            # truncation: CLIP reads at most 77 tokens; a longer text would overrun its position table
            inputs = self._proc(text=new, padding=True, truncation=True, return_tensors="pt").to(self.device)
            with torch.inference_mode():
                t = _pooled(self._model.get_text_features(input_ids=inputs["input_ids"],
                                                          attention_mask=inputs["attention_mask"]))
            for text, vec in zip(new, _unit(t.cpu().numpy().astype(float))):
                self._text_cache[text] = vec
        if not texts:
            return np.zeros((0, self.dim))
        return np.stack([self._text_cache[t] for t in texts])

    def similarities(self, crop_rgb: np.ndarray, texts: list[str]) -> np.ndarray:
        """(N,) cosine similarities between the crop's phi_v and each text's phi_t, in [-1, 1]."""
        return self.phi_t(texts) @ self.phi_v(crop_rgb)

    def object_similarities(self, frame: RGBDFrame, box: tuple[int, int, int, int] | None,
                            texts: list[str]) -> np.ndarray:
        """`similarities` for the object inside `box` of the frame (a Detection's box)."""
        return self.similarities(self.crop(frame, box), texts)


def _unit(x: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(x, axis=-1, keepdims=True)
    return x / np.where(n > 0, n, 1.0)
