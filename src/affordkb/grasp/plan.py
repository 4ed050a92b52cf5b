"""A grasp plan: ranked candidates with every score term, the part, the reason, and the proof."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from affordkb.grasp.candidate import GraspCandidate
from affordkb.kb.namespace import shorten

GRASPNET_COLUMNS = ["score", "width", "height", "depth", "R00", "R01", "R02", "R10", "R11", "R12",
                    "R20", "R21", "R22", "tx", "ty", "tz", "object_id"]


@dataclass
class GraspPlan:
    """What the planner decided for one task and object.

    Attributes:
        ranked: the acceptable candidates, best first by the method's score.
        rejected: how many candidates each reason turned down (`collides(path)`, `forbidden_part(...)`).
        unchecked: how many the rules would take but whose collisions were never checked: they ranked below the
            best acceptable ones, so no check could have changed the plan (their reason is `unchecked`).
        grasp_parts / forbidden_parts: what the knowledge base says of the object for the task.
        explanation: the proof (text) of why the first candidate was chosen.
    """

    scene: str
    task: str
    object: str
    method: str
    ranked: list[GraspCandidate]
    candidates: int
    rejected: dict[str, int] = field(default_factory=dict)
    unchecked: int = 0
    grasp_parts: list[str] = field(default_factory=list)
    forbidden_parts: list[str] = field(default_factory=list)
    explanation: str = ""
    timings: dict[str, float] = field(default_factory=dict)
    reasons: dict[int, str] = field(default_factory=dict)  # candidate id -> why it was rejected
    finger_height: float = 0.0
    finger_depth: float = 0.0

    @property
    def best(self) -> GraspCandidate | None:
        return self.ranked[0] if self.ranked else None

    def score_of(self, c: GraspCandidate) -> float:
        return c.s_geom if self.method in ("geometry", "collision") else float(c.s_stable or 0.0)

    def to_graspnet(self, object_id: int = 0) -> np.ndarray:
        """graspnetAPI's rows: [score, width, height, depth, R (row-major 9), t (3), object_id], one per grasp.

        graspnetAPI's gripper frame approaches along its x axis and closes along y; ours approaches along z
        and closes along x, so R's columns are reordered (x_gn = z, y_gn = x, z_gn = x_gn cross y_gn = y).
        """
        rows = []
        for c in self.ranked:
            r = c.pose[:3, :3]
            r_gn = np.column_stack([r[:, 2], r[:, 0], r[:, 1]])
            rows.append([self.score_of(c), c.width, self.finger_height, self.finger_depth,
                         *r_gn.reshape(-1), *c.pose[:3, 3], object_id])
        return np.array(rows, dtype=np.float64).reshape(-1, 17)

    def to_dict(self, top: int = 10) -> dict:
        return {
            "scene": self.scene, "task": self.task, "object": self.object, "method": self.method,
            "candidates": self.candidates, "rejected": self.rejected, "unchecked": self.unchecked,
            "grasp_parts": self.grasp_parts,
            "forbidden_parts": self.forbidden_parts, "explanation": self.explanation, "timings_ms": self.timings,
            "ranked": [candidate_dict(c, "acceptable") for c in self.ranked[:top]],
        }

    def summary(self, top: int = 5) -> str:
        lines = [f"plan for {shorten(self.task)} with {self.object} ({self.method}): {len(self.ranked)} of "
                 f"{self.candidates} candidates acceptable"]
        if self.grasp_parts or self.forbidden_parts:
            lines.append(f"  knowledge: grasp part {', '.join(self.grasp_parts) or '-'}; "
                         f"forbidden {', '.join(self.forbidden_parts) or '-'}")
        if self.rejected:
            lines.append("  rejected: " + ", ".join(f"{n} {why}" for why, n in Counter(self.rejected).most_common()))
        if self.unchecked:
            lines.append(f"  not checked (ranked below those): {self.unchecked}")
        lines.append(f"  {'rank':>4} {'id':>5} {'part':14} {'s_geom':>7} {'s_stable':>8} {'com d':>7} {'width':>6}")
        for i, c in enumerate(self.ranked[:top], 1):
            lines.append(f"  {i:4d} {c.id:5d} {c.part:14} {c.s_geom:7.3f} {c.s_stable or 0:8.3f} "
                         f"{(c.com_distance or 0) * 100:6.1f}cm {c.width * 100:5.1f}cm")
        return "\n".join(lines)


def candidate_dict(c: GraspCandidate, reason: str) -> dict:
    return {"id": c.id, "part": c.part, "pose": np.round(c.pose, 6).tolist(), "width": c.width,
            "s_geom": c.s_geom, "s_stable": c.s_stable, "com_distance": c.com_distance,
            "collision_free": c.collision_free, "collides_with": list(c.collides_with), "reason": reason}
