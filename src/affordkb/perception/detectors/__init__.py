"""Detectors behind one interface, chosen by name from a registry."""

from affordkb.perception.detectors import owlv2_sam  # noqa: F401  (registers "owlv2"; loads no model until one is built)
from affordkb.perception.detectors.base import DETECTORS, Detection, Detector, make_detector
from affordkb.perception.detectors.sim import SimDetector

__all__ = ["DETECTORS", "Detection", "Detector", "SimDetector", "make_detector"]
