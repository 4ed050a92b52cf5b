"""The detector interface and its registry."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from affordkb.perception.frame import RGBDFrame

log = logging.getLogger(__name__)


@dataclass
class Detection:
    """One detected object: its label (free text or a category name), mask, box and score.

    `name` is the instance name when the source knows it (the simulator does); `parts` maps part names to
    masks when the source segments parts.
    """

    label: str
    mask: np.ndarray
    score: float = 1.0
    name: str | None = None
    box: tuple[int, int, int, int] | None = None  # x0, y0, x1, y1 (pixels, inclusive-exclusive)
    parts: dict[str, np.ndarray] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.box is None and self.mask.any():
            ys, xs = np.nonzero(self.mask)
            self.box = (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)


class Detector(Protocol):
    """Finds objects in a frame. `prompts` are the labels an open-vocabulary detector looks for."""

    name: str

    def detect(self, frame: RGBDFrame, prompts: list[str] | None = None) -> list[Detection]: ...


DETECTORS: dict[str, Callable[..., Detector]] = {}


def register(name: str):
    def deco(factory):
        DETECTORS[name] = factory
        return factory
    return deco


class BackendUnavailable(RuntimeError):
    """A detector backend cannot run here (weights not on disk, package not installed)."""


def make_detector(name: str = "sim", fallback: str | None = "sim", **options) -> Detector:
    """The detector called `name`; when its backend is unavailable, say so and use `fallback`."""
    if name not in DETECTORS:
        raise KeyError(f"unknown detector {name!r}; known: {', '.join(sorted(DETECTORS))}")
    try:
        return DETECTORS[name](**options)
    except BackendUnavailable as e:
        if fallback is None or fallback == name:
            raise
        log.warning("detector %s is unavailable (%s); using %s", name, e, fallback)
        return DETECTORS[fallback]()
