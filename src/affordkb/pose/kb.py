"""Pose estimates as knowledge: the triples of one ``akb:PoseEstimate`` node, and its two literals.

A pose is an ``akb:Pose`` literal, ``"x y z qw qx qy qz"`` (position in metres, a unit quaternion, world frame);
a covariance an ``akb:Covariance6``, its 36 numbers row-major in the estimator's order [rx, ry, rz, tx, ty, tz]
(see :mod:`affordkb.pose.estimate`). Every number is written with ``repr``, so a reader gets back the very floats
that were written: a covariance round-trips exactly, a pose's position too, and its rotation to the rounding of
the quaternion conversion (about 1e-16). Whether a covariance is symmetric, finite and non-negative on its
diagonal is the store's validation to judge (ontology/shapes.ttl), which names the triple it refuses.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from rdflib import RDF, Literal, URIRef
from scipy.spatial.transform import Rotation

from affordkb.kb.namespace import AKB
from affordkb.kb.terms import Triple

if TYPE_CHECKING:  # the estimator needs small_gicp (the pose extra); writing its results does not
    from affordkb.pose.estimate import PoseEstimate

NODE_PREFIX = "pose_"
_RIGID_TOL = 1e-4  # how far from a rotation a matrix may be (as PoseTracker accepts)
_UNIT_TOL = 1e-3  # how far from 1 a written quaternion's norm may be (it is normalised on reading)


def estimate_node(name: str) -> URIRef:
    """The default node of an object's estimate: ``akb:pose_<object>``."""
    return AKB[NODE_PREFIX + name]


def estimate_triples(estimate: PoseEstimate, node_name: str | None = None) -> list[Triple]:
    """The triples of one akb:PoseEstimate node: what it estimates, the pose, its covariance, time, source, fitness.

    The node is ``akb:pose_<object>`` unless ``node_name`` (a local name) says otherwise. One node per object
    means that when the scene writer diffs a newer estimate of the same object against the store, the old
    pose, covariance, time and fitness are removed and the new ones added on the same node, rather than a
    second estimate piling up; give ``node_name`` to keep estimates side by side (one per source).

    The object itself (``akb:<name>`` and its category) is the scene graph's to write: the shapes want
    ``akb:estimateOf`` to point at an object with a category. The estimate's ``rmse`` has no term and is left out.

    Raises:
        ValueError: the pose is not a rigid 4x4 transform or the covariance is not 6x6.
    """
    node = AKB[node_name] if node_name is not None else estimate_node(estimate.name)
    out: list[Triple] = [
        (node, RDF.type, AKB.PoseEstimate),
        (node, AKB.estimateOf, AKB[estimate.name]),
        (node, AKB.pose, pose_literal(estimate.pose)),
        (node, AKB.poseCovariance, covariance_literal(estimate.covariance)),
        (node, AKB.time, Literal(float(estimate.time))),
        (node, AKB.poseSource, Literal(str(estimate.source))),
    ]
    if estimate.fitness is not None:
        out.append((node, AKB.fitness, Literal(float(estimate.fitness))))
    return out


def pose_literal(T: np.ndarray) -> Literal:
    """The akb:Pose literal of a 4x4 T_world_object; the quaternion is written with qw >= 0.

    Raises:
        ValueError: T is not a finite 4x4 rigid transform (a rotation, a translation, last row 0 0 0 1).
    """
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise ValueError(f"a pose is a finite 4x4 matrix, got shape {T.shape}")
    R = T[:3, :3]
    if (np.abs(T[3] - [0, 0, 0, 1]).max() > 1e-9 or np.abs(R.T @ R - np.eye(3)).max() > _RIGID_TOL
            or np.linalg.det(R) <= 0):
        raise ValueError("a pose is a rigid transform: a rotation, a translation, last row 0 0 0 1")
    x, y, z, w = Rotation.from_matrix(R).as_quat()  # scalar last
    q = [w, x, y, z] if w >= 0 else [-w, -x, -y, -z]
    return Literal(_words([*T[:3, 3], *q]), datatype=AKB.Pose)


def read_pose(literal: Literal | str) -> np.ndarray:
    """The 4x4 T_world_object of an akb:Pose literal (its quaternion normalised).

    Raises:
        ValueError: not seven finite numbers, a quaternion far from unit length, or a literal of another datatype.
    """
    v = _numbers(literal, AKB.Pose, 7)
    q = np.array(v[3:])
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > _UNIT_TOL:
        raise ValueError(f"akb:Pose {str(literal)!r}: the quaternion's norm is {norm:.6g}, not 1")
    T = np.eye(4)
    T[:3, :3] = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
    T[:3, 3] = v[:3]
    return T


def covariance_literal(C: np.ndarray) -> Literal:
    """The akb:Covariance6 literal of a 6x6 covariance: 36 numbers, row-major, written exactly.

    The values are not judged here: the store refuses one that is not finite, not symmetric or has a negative
    variance, naming the triple.

    Raises:
        ValueError: C is not 6x6.
    """
    C = np.asarray(C, dtype=float)
    if C.shape != (6, 6):
        raise ValueError(f"a pose covariance is 6x6 ([rx, ry, rz, tx, ty, tz]), got shape {C.shape}")
    return Literal(_words(C.reshape(36)), datatype=AKB.Covariance6)


def read_covariance(literal: Literal | str) -> np.ndarray:
    """The 6x6 covariance of an akb:Covariance6 literal, exactly the floats written.

    Raises:
        ValueError: not 36 finite numbers, or a literal of another datatype.
    """
    return np.array(_numbers(literal, AKB.Covariance6, 36)).reshape(6, 6)


def _words(values) -> str:
    return " ".join(repr(float(x)) for x in values)


def _numbers(literal: Literal | str, datatype: URIRef, n: int) -> list[float]:
    name = "akb:" + datatype.split("#")[-1]
    if isinstance(literal, Literal) and literal.datatype is not None and literal.datatype != datatype:
        raise ValueError(f"expected an {name} literal, got one of datatype <{literal.datatype}>")
    words = str(literal).split(" ")
    try:
        values = [float(w) for w in words]
    except ValueError:
        raise ValueError(f"{name} {str(literal)!r} holds something that is not a number") from None
    if len(values) != n:
        raise ValueError(f"{name} has {n} numbers, {str(literal)!r} has {len(values)}")
    if not all(math.isfinite(x) for x in values):
        raise ValueError(f"{name} {str(literal)!r} holds a number that is not finite")
    return values


__all__ = ["covariance_literal", "estimate_node", "estimate_triples", "pose_literal", "read_covariance", "read_pose"]
