"""The Panda hand as convex boxes in the grasp frame, for python-fcl collision checks.

Dimensions live in panda_hand.json (measured from robosuite's PandaGripper); this module only places
them. Grasp frame = robosuite's grip site: x the finger-closing axis, z the approach direction, origin
between the pads.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import fcl
import numpy as np

DATA = Path(__file__).with_name("panda_hand.json")
KINDS = ("palm", "finger", "pad")
_SIGNS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=float)


@dataclass(frozen=True)
class HandBox:
    """One box of the hand: ``frame`` "hand" (fixed) or "jaw" (on the +x finger, x from the pad's inner face)."""

    name: str
    kind: str
    frame: str
    lo: np.ndarray
    hi: np.ndarray

    def __post_init__(self) -> None:
        if self.kind not in KINDS or self.frame not in ("hand", "jaw"):
            raise ValueError(f"hand box {self.name}: bad kind {self.kind!r} or frame {self.frame!r}")


@dataclass(frozen=True)
class HandPiece:
    """A placed box: its name ("finger_tip+"), kind, corners (8, 3) in the world and the fcl object.

    Corners follow one order for every box (index = 4 i + 2 j + k for the low/high side on x, y, z of the
    box's own frame), which the collision checker's exact sweeps rely on.
    """

    name: str
    kind: str
    corners: np.ndarray
    obj: fcl.CollisionObject


class PandaHand:
    """The Panda hand: boxes for the palm, two fingers and their pads.

    Args:
        boxes: The hand's boxes (jaw boxes given once, for the +x finger).
        max_opening: Nominal maximum opening (m).
        usable_opening: Pad gap the simulated hand really reaches (m); widths plus clearance must fit.
        clearance: Extra total opening around the object's width when the hand is placed (m).
        max_contact_depth: How far the hand may back off along the approach from the contacts (m).
    """

    def __init__(self, boxes: list[HandBox], max_opening: float, usable_opening: float, clearance: float,
                 max_contact_depth: float = 0.0):
        self.boxes = boxes
        self.max_opening = max_opening
        self.usable_opening = usable_opening
        self.clearance = clearance
        self.max_contact_depth = max_contact_depth
        # Per box: corners in its own frame, and the size/centre an fcl.Box wants.
        self._local = [b.lo + _SIGNS * (b.hi - b.lo) for b in boxes]
        self._geoms = [fcl.Box(*(b.hi - b.lo)) for b in boxes]
        # Placed pieces (jaw boxes twice, mirrored): corners at a closed jaw, and how they move with the gap.
        names, kinds, base, move, geoms = [], [], [], [], []
        for b, c, g in zip(boxes, self._local, self._geoms):
            for suffix, sx in ((("", 1.0),) if b.frame == "hand" else (("+", 1.0), ("-", -1.0))):
                names.append(b.name + suffix)
                kinds.append(b.kind)
                base.append(c * np.array([sx, 1.0, 1.0]))
                move.append([sx / 2, 0.0, 0.0] if b.frame == "jaw" else [0.0, 0.0, 0.0])
                geoms.append(g)
        self.piece_names, self.piece_kinds = names, kinds
        self._base, self._move, self._piece_geoms = np.array(base), np.array(move)[:, None, :], geoms

    @classmethod
    def load(cls, path: Path | str = DATA) -> PandaHand:
        """The hand described by a JSON file (default: the packaged panda_hand.json)."""
        return _load(str(path))

    # -- sizes -------------------------------------------------------------------------------------
    def fits(self, width: float) -> bool:
        """True when an object this wide (m) fits between the pads with the clearance."""
        return width + self.clearance <= self.usable_opening + 1e-12

    @property
    def palm_offset(self) -> float:
        """Distance from the grip site back to the palm's face along the approach (m)."""
        return -max(b.hi[2] for b in self.boxes if b.kind == "palm")

    @property
    def palm_half_extent(self) -> np.ndarray:
        """Half extents (x, y) of the palm's face around the approach axis (m)."""
        palm = [b for b in self.boxes if b.kind == "palm"]
        return np.max([np.maximum(np.abs(b.lo[:2]), np.abs(b.hi[:2])) for b in palm], axis=0)

    # -- placing -----------------------------------------------------------------------------------
    def corners(self, pose: np.ndarray, gap: float) -> np.ndarray:
        """(pieces, 8, 3) world corners of every placed box at a 4x4 grasp pose, pads ``gap`` apart."""
        local = self._base + gap * self._move
        return local @ pose[:3, :3].T + pose[:3, 3]

    def placed(self, pose: np.ndarray, gap: float) -> list[HandPiece]:
        """Every box at a 4x4 grasp pose with the pads ``gap`` apart: corners and fcl boxes (world frame)."""
        rot = pose[:3, :3]
        out = []
        for name, kind, c, g in zip(self.piece_names, self.piece_kinds, self.corners(pose, gap), self._piece_geoms):
            out.append(HandPiece(name, kind, c, fcl.CollisionObject(g, fcl.Transform(rot, c.mean(axis=0)))))
        return out

    def pieces(self, pose: np.ndarray, width: float) -> list[fcl.CollisionObject]:
        """The hand at a 4x4 world grasp pose with the fingers opened to ``width`` plus the clearance."""
        return [p.obj for p in self.placed(pose, width + self.clearance)]


@lru_cache(maxsize=4)
def _load(path: str) -> PandaHand:
    raw = json.loads(Path(path).read_text())
    boxes = [HandBox(b["name"], b["kind"], b["frame"], np.asarray(b["lo"], float), np.asarray(b["hi"], float))
             for b in raw["boxes"]]
    return PandaHand(boxes, float(raw["max_opening"]), float(raw["usable_opening"]), float(raw["clearance"]),
                     float(raw.get("max_contact_depth", 0.0)))
