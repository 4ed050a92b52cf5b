"""A scene known only through camera frames: perceive each frame into the scene's graph, plan on what was seen.

This is the real robot's path: no simulator anywhere. A frame (RGB-D, intrinsics, camera pose; see
:class:`~affordkb.perception.frame.RGBDFrame`) becomes a scene graph written into the store; a grasp plan is made
on the perceived geometry: each object's observed points completed for the sides the camera does not see (a
round body mirrored about its axis, everything extended down to the fitted table), their centre of mass, and the
table's fitted plane. ``POST /scenes/{id}/frames`` and ``affordkb plan --frame`` use it; the simulated
:class:`~affordkb.pipeline.Pipeline` uses the same planning in its perceived mode.
"""

from __future__ import annotations

import dataclasses

from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.grasp.candidate import GraspCandidate
from affordkb.grasp.collision import CollisionChecker
from affordkb.grasp.force import GripKnowledge, commanded_grip_force
from affordkb.grasp.plan import GraspPlan
from affordkb.grasp.planner import GraspPlanner, Veto
from affordkb.kb.engine import PrologEngine, shared_engine
from affordkb.kb.goals import Var, conj, goal
from affordkb.kb.namespace import AKB
from affordkb.kb.store import Store, knowledge_graph
from affordkb.perception.frame import RGBDFrame
from affordkb.perception.scene_graph import SceneGraph, SceneGraphBuilder, SceneWriter


class PerceivedScene:
    """One scene's graph in the store, the perception that writes it and the planner that plans on it."""

    def __init__(self, scene: str, engine: PrologEngine | None = None, store: Store | None = None,
                 builder: SceneGraphBuilder | None = None, encoder: str = "auto", robot_base=None) -> None:
        self.scene = scene
        self.engine = engine or shared_engine()
        if store is None:
            store = Store(engine=self.engine)
            # The engine outlives scenes: a scene of this name left in Prolog by an earlier one would mix its
            # triples with ours (two risk scores on one edge).
            store.drop(scene)
        self.store = store
        self.kb = builder.kb if builder is not None else knowledge_graph()
        self.builder = builder or SceneGraphBuilder(self.kb, encoder=encoder, robot_base=robot_base)
        self.writer = SceneWriter(self.store, scene)
        self.planner = GraspPlanner(self.engine)
        self.frame: RGBDFrame | None = None
        self.graph: SceneGraph | None = None
        self.written: tuple[int, int] = (0, 0)  # (added, removed) triples of the last perceive's write
        # Observers told of each plan (``planned(plan)``) and, on a simulated pipeline, each monitor made
        # (``watch(monitor)``, returning the monitor to use): a video recorder. They only observe.
        self.watchers: list = []
        self.targets: dict[str, ObjectGeometry] = {}  # each object's geometry as its last plan had it

    def perceive_frame(self, frame: RGBDFrame, target: str | None = None, held: str | None = None,
                       detector=None, expect=()) -> SceneGraph:
        """Build the frame's scene graph and write it (as a diff) into the scene's graph. ``expect``: the named
        objects the robot expects (perception.association.Expected), for detections that do not name theirs.
        Raises FrameError (naming what is wrong) on a malformed frame, NotPerceived when ``target`` or ``held``
        is not seen."""
        self.frame = frame
        self.graph = self.builder.build(frame, target=target, held=held, detector=detector, expect=expect)
        self.written = self.writer.write(self.graph)
        return self.graph

    def find(self, category) -> str:
        """The perceived object of a category (IRI or local name), asked of the knowledge base."""
        cls = category if str(category).startswith("http") else str(AKB[str(category)])
        o = Var("O")
        rows = self.engine.query(conj(goal("instance_of", o, cls), goal("object", o)), scene=self.scene, limit=10).rows
        if not rows:
            raise LookupError(f"no perceived object of category {cls.split('#')[-1]} in scene {self.scene}")
        return str(rows[0]["O"]).split("#")[-1]

    def plan(self, task: str, obj: str, method: str = "full", veto: Veto | None = None
             ) -> tuple[GraspPlan, ObjectGeometry, CollisionChecker]:
        """Plan a grasp for ``task`` on ``obj``: its category, parts and the knowledge from the scene graph, its
        geometry and the obstacles' from :meth:`scene_geometry`. ``veto`` rules candidates out beyond the
        planner's checks (see GraspPlanner.plan; a replan passes the monitor's)."""
        geometries, table_top = self.scene_geometry()
        self.planner.settings = dataclasses.replace(self.planner.settings, min_part_samples=self.min_part_samples())
        if obj not in geometries:
            raise LookupError(f"no perceived object {obj!r} to plan for; perceived: {', '.join(sorted(geometries))}")
        # The hand opens fully before it closes on the object (as Skills.pick does): check that motion.
        checker = CollisionChecker.from_geometries(geometries, table_top, preshape=False,
                                                   self_margin=self.self_margin())
        target = self.targets[obj] = geometries[obj]
        plan = self.planner.plan(self.scene, task, target, checker, method, veto=veto)
        for w in self.watchers:
            w.planned(plan)
        return plan, target, checker

    def grip_knowledge(self, obj: str) -> GripKnowledge:
        """What the robot knows to size its grip on ``obj`` (grasp.force): the perceived mass, the centre of mass its
        last plan had, and the friction prior of its category's material."""
        seen = {o.name: o for o in self.graph.objects} if self.graph is not None else {}
        o, target = seen.get(obj), self.targets.get(obj)
        return GripKnowledge(o.mass if o is not None else None, target.com if target is not None else None,
                             self.builder.know.friction(o.category) if o is not None else None)

    def grip_force(self, obj: str, c: GraspCandidate) -> float:
        """The force (N per pad) to squeeze grasp ``c`` of ``obj`` with (grasp.force.commanded_grip_force)."""
        return commanded_grip_force(c, self.grip_knowledge(obj))

    def min_part_samples(self) -> int:
        """Surface points drawn on each perceived part at the least (kb/params.ttl perceived_min_part_samples)."""
        from affordkb.kb.params import param

        return int(param("perceived_min_part_samples"))

    def self_margin(self) -> float:
        """How far the hand may reach into the perceived object it grasps (kb/params.ttl perceived_self_margin):
        the error of its completed hull."""
        from affordkb.kb.params import param

        return float(param("perceived_self_margin"))

    def scene_geometry(self) -> tuple[dict[str, ObjectGeometry], float]:
        """Every perceived object's completed geometry and the fitted table's height."""
        from affordkb.perception.completion import perceived_obstacles

        if self.graph is None:
            raise LookupError(f"scene {self.scene} has no perceived frame to plan on")
        support = self.support()
        if support is None:
            raise LookupError("no table (support plane) was perceived to plan on")
        return perceived_obstacles(self.graph.objects, support, self.builder.know), support.z

    def support(self):
        """The table's plane as the last frame showed it (None when it showed none)."""
        return self.graph.support if self.graph is not None else None
