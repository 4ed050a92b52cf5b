"""Grasp scores: eq. (3), the centre-of-mass aware stability of a candidate."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from affordkb.grasp.candidate import GraspCandidate
from affordkb.kb.params import param


def stability(candidates: Iterable[GraspCandidate], com, lambda_com: float | None = None) -> list[GraspCandidate]:
    """Eq. (3): s_stable = s_geom * exp(-lambda_com * ||p(g) - CoM||^2), p(g) the contacts' midpoint.

    Sets ``s_stable`` and ``com_distance`` on every candidate and returns them (same objects, same order).

    Args:
        candidates: The candidates.
        com: Centre of mass (world, m), from the KB's mass model or from perception.
        lambda_com: Sensitivity (1/m^2); default ``lambda_com`` of kb/params.ttl.
    """
    lam = param("lambda_com") if lambda_com is None else float(lambda_com)
    com = np.asarray(com, dtype=float)
    out = list(candidates)
    if not out:
        return out
    d = np.linalg.norm(np.array([c.contacts for c in out]).mean(axis=1) - com, axis=1)  # p(g): contacts' midpoint
    stable = np.array([c.s_geom for c in out]) * np.exp(-lam * d * d)
    for c, di, si in zip(out, d.tolist(), stable.tolist()):
        c.com_distance = di
        c.s_stable = si
    return out
