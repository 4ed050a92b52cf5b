"""The simulator as a source of object poses and geometry: the true state, for oracle runs and for judging.

:class:`SimPoses` answers what the execution monitor asks of a pose source
(``affordkb.execution.poses.PoseSource``): where each object is, its joints, and its convex pieces there.
"""

from __future__ import annotations

import numpy as np

from affordkb.geometry.object_geometry import ObjectGeometry


class RootBodyPoses:
    """``object_pose`` and ``object_pose_matrix`` of an environment whose ``body_ids`` name each object's root body:
    the simulator's state, read through the guard (:func:`affordkb.sim.oracle.oracle_read`)."""

    def object_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and (w, x, y, z) quaternion of an object's root body."""
        from affordkb.sim.oracle import oracle_read

        oracle_read(self, "env.object_pose")
        bid = self.body_ids[name]
        return self.sim.data.body_xpos[bid].copy(), self.sim.data.body_xquat[bid].copy()

    def object_pose_matrix(self, name: str) -> np.ndarray:
        from affordkb.sim.oracle import oracle_read

        oracle_read(self, "env.object_pose_matrix")
        bid = self.body_ids[name]
        t = np.eye(4)
        t[:3, :3] = self.sim.data.body_xmat[bid].reshape(3, 3)
        t[:3, 3] = self.sim.data.body_xpos[bid]
        return t


def object_geometry(env, name: str) -> ObjectGeometry:
    """Object ``name`` of an :class:`~affordkb.sim.env.AffordEnv` where it is now (moving bodies included)."""
    model = env.layout.model(name)
    body_poses = {b.name: env.body_pose_matrix(name, b.name) for b in model.bodies}
    return ObjectGeometry.from_model(model, env.object_pose_matrix(name), body_poses)


def object_mass(env, name: str) -> float:
    """The mass (kg) of object ``name``'s bodies in the simulation (the trial's densities)."""
    from affordkb.sim.oracle import oracle_read

    oracle_read(env, "the mass of an object")
    m = env.sim.model
    bodies = np.unique(m.geom_bodyid[env.object_geom_ids[name]])
    return float(m.body_mass[bodies].sum())


def scene_geometries(env, names: list[str] | None = None) -> dict[str, ObjectGeometry]:
    """Every object of an environment (or those named) where it is now."""
    return {n: object_geometry(env, n) for n in (names or env.layout.names)}


class SimPoses:
    """Object poses, joint positions and geometry read from a simulated environment (ground truth)."""

    def __init__(self, env) -> None:
        self.env = env

    @property
    def names(self) -> list[str]:
        """The objects of the scene."""
        return list(self.env.objects)

    @property
    def time(self) -> float:
        """The simulated time of the poses (s)."""
        return float(self.env.sim.data.time)

    def pose(self, name: str) -> np.ndarray:
        """The object's 4x4 world pose."""
        return self.env.object_pose_matrix(name)

    def joints(self, name: str) -> tuple[float, ...]:
        """The positions of the object's joints (a fixture's door or drawer), in its bodies' order."""
        model = self.env.layout.model(name)
        return tuple(self.env.joint_position(name, b.name) for b in model.bodies if b.joint is not None)

    def geometry(self, name: str) -> ObjectGeometry:
        """The object's convex pieces where it is now."""
        return object_geometry(self.env, name)
