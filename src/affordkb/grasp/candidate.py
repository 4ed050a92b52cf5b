"""A grasp candidate g_i = (T_i, w_i, s_i) and the score terms the planner and the KB see."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class GraspCandidate:
    """One grasp of an object's part.

    Attributes:
        id: Unique within one sampler call.
        object: The object's name.
        part: The part's name ("handle"), or the object's name when it has no parts.
        pose: 4x4 world pose of the grip site: columns x = finger-closing axis, y = z cross x,
            z = approach direction, translation = grip site between the pads.
        width: Distance between the two contacts (m).
        contacts: (2, 3) contact points (world).
        normals: (2, 3) outward surface normals at the contacts.
        s_geom: Geometric score in [0, 1] from the normals' alignment with the jaw line (1 = antipodal).
        s_stable: Eq. (3), set by :func:`affordkb.grasp.scores.stability`.
        com_distance: ||p(g) - CoM|| (m), set with s_stable.
        collision_free: No hit at the grasp, on the approach or on the lift (None: not checked).
        static_free: No hit of the hand at the grasp pose alone (None: not checked).
        collides_with: Names the hand hits ("table" included).
        reason: Why the candidate was chosen or rejected (the plan that ranked it says).
        seated: The grip site is backed off where the palm would meet the object (sampler.seat); False: still
            at the contacts' midpoint, as a planner leaves the candidates it never checks.
    """

    id: int
    object: str
    part: str
    pose: np.ndarray
    width: float
    contacts: np.ndarray
    normals: np.ndarray
    s_geom: float
    s_stable: float | None = None
    com_distance: float | None = None
    collision_free: bool | None = None
    static_free: bool | None = None
    collides_with: list[str] = field(default_factory=list)
    reason: str = ""
    seated: bool = True

    @property
    def approach(self) -> np.ndarray:
        return self.pose[:3, 2]

    @property
    def position(self) -> np.ndarray:
        return self.pose[:3, 3]

    @property
    def closing(self) -> np.ndarray:
        return self.pose[:3, 0]

    @property
    def midpoint(self) -> np.ndarray:
        """p(g) of eq. (3): the contacts' midpoint (the grip site may sit behind it along the approach)."""
        return self.contacts.mean(axis=0)
