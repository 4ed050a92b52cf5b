"""Where the execution monitor gets object poses from: a :class:`PoseSource`.

The simulator's true state is one (``affordkb.sim.poses.SimPoses``); a pose tracker on perception is another.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from affordkb.geometry.object_geometry import ObjectGeometry


class PoseSource(Protocol):
    """Object poses as the executive sees them, at one time."""

    @property
    def names(self) -> list[str]:
        """The objects it knows."""
        ...

    @property
    def time(self) -> float:
        """The time of the poses (s)."""
        ...

    def pose(self, name: str) -> np.ndarray:
        """The object's 4x4 world pose."""
        ...

    def joints(self, name: str) -> tuple[float, ...]:
        """The positions of the object's joints (empty for a rigid object)."""
        ...

    def geometry(self, name: str) -> ObjectGeometry:
        """The object's convex pieces (world frame) where it is now."""
        ...
