"""Which simulated object each perceived one is: the judge's reading, never the robot's.

Perception names what it sees (``mug0``, ``mug1``) by what it expects and in the order it sees things; with two
mugs on the table its ``mug0`` can be the simulator's ``mug1``. Whatever the judge measures of an object the robot
names (its lift, its slip in the hand, the force on it) it must measure on the object the robot acted on, so it
asks here, after each look, which simulated object each perceived one is.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from scipy.optimize import linear_sum_assignment


def identify(env, seen: Iterable[tuple[str, str, np.ndarray]]) -> dict[str, str]:
    """Perceived name -> the simulator's name, for ``seen`` as (name, category's local name, a point on it).

    Per category, the perceived objects and the simulator's are paired so that the sum of their distances in the
    table's plane is least (the Hungarian method); one further than params.json's measure.identity_distance from
    its pair is none of them (a false detection) and keeps its own name. Reads the simulator's state: call it
    :func:`outside` the robot's decisions (:mod:`affordkb.sim.oracle`)."""
    by_cat: dict[str, list[tuple[str, np.ndarray]]] = {}
    for name, cat, at in seen:
        by_cat.setdefault(cat, []).append((name, np.asarray(at, dtype=float)))
    out: dict[str, str] = {}
    categories = env.object_categories() if hasattr(env, "object_categories") else {
        n: o.model.category for n, o in env.objects.items()}
    for cat, mine in by_cat.items():
        sims = [n for n, c in categories.items() if c == cat]
        if not sims:
            continue
        where = np.array([env.object_pose(n)[0][:2] for n in sims])
        cost = np.linalg.norm(np.array([p[:2] for _n, p in mine])[:, None, :] - where[None, :, :], axis=2)
        limit = env.params.measure.identity_distance
        # A pair beyond the limit costs more than any within it, so that a false detection far away is left out
        # rather than taking a real object's pair and pushing that object onto a far one.
        far = np.where(cost > limit, cost + limit * (1 + cost.size), cost)
        for i, j in zip(*linear_sum_assignment(far)):
            if cost[i, j] <= limit:
                out[mine[i][0]] = sims[j]
    return out
