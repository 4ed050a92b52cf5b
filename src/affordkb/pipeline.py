"""One scene end to end: simulate, perceive, write the scene graph, plan a grasp, execute it.

The demo, `affordkb plan` and the task runs share this; each step is a method so that a caller can stop
after any of them (plan without executing, perceive without planning). It composes the layers below:
the simulator (``sim``), perception, the knowledge base, the planner (``grasp``) and the executive with its
monitor (``execution``).
"""

from __future__ import annotations

from collections.abc import Iterable

from affordkb.execution.executive import Execution, Executive
from affordkb.execution.knowledge import StoreKB
from affordkb.execution.monitor import ExecutionMonitor
from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.grasp.collision import CollisionChecker
from affordkb.grasp.plan import GraspPlan
from affordkb.grasp.planner import GraspPlanner, Veto
from affordkb.kb.engine import PrologEngine, shared_engine
from affordkb.kb.goals import Var, conj, goal
from affordkb.kb.namespace import AKB
from affordkb.kb.store import Store, knowledge_graph
from affordkb.perception.scene_graph import SceneGraph, SceneGraphBuilder, SceneWriter
from affordkb.perception.sources import frame_from_sim
from affordkb.sim.params import ROBOT_BASE

POSE_SOURCES = ("oracle", "tracker")


class Pipeline:
    """A built-in scene with its knowledge base, perception, planner and executive."""

    def __init__(self, scene: str, seed: int = 0, engine: PrologEngine | None = None, store: Store | None = None,
                 encoder: str = "auto", camera: str = "agentview", size: int = 256, layout=None,
                 target: str | None = None, builder: SceneGraphBuilder | None = None, poses: str = "oracle") -> None:
        """`scene` names a built-in scene, or, with `layout` given, only the scene's graph in the store.
        `builder` shares a scene-graph builder (its language model takes seconds to load) across pipelines.
        `poses` is where the execution monitor gets object poses: "oracle" (the simulator's state) or "tracker"
        (the pose stage on the camera: :class:`~affordkb.pose.source.TrackedPoses`)."""
        if poses not in POSE_SOURCES:
            raise ValueError(f"unknown pose source {poses!r}; known: {', '.join(POSE_SOURCES)}")
        from affordkb.sim.builtin import builtin_scene

        self.scene, self.seed, self.camera, self.size = scene, seed, camera, size
        if layout is None:
            self.layout, self.target = builtin_scene(scene, seed)
        else:
            self.layout, self.target = layout, target
        self.engine = engine or shared_engine()
        if store is None:
            store = Store(engine=self.engine)
            # The engine outlives pipelines: a scene of this name left in Prolog by an earlier pipeline
            # would mix its triples with ours (two risk scores on one edge).
            store.drop(scene)
        self.store = store
        self.kb = builder.kb if builder is not None else knowledge_graph()
        self.builder = builder or SceneGraphBuilder(self.kb, encoder=encoder, robot_base=ROBOT_BASE)
        self.writer = SceneWriter(self.store, scene)
        self.planner = GraspPlanner(self.engine)
        self.env = None
        self.cameras = None  # one offscreen renderer per environment, made on the first render
        self.frame = None
        self.graph: SceneGraph | None = None
        self.written: tuple[int, int] = (0, 0)  # (added, removed) triples of the last perceive's write
        self.skills = None  # the live Skills after execute (the object held), for carry and the caller
        self.monitors: list[ExecutionMonitor] = []  # the execution monitors of the last execute and carries since
        self.poses = poses
        self.tracked = None  # the TrackedPoses of this episode (poses="tracker"), made by the first monitor
        self._meshes = None  # the scene's object meshes, exported once (what a user registers as CAD files)
        self._estimates: dict[str, list] = {}  # the PoseEstimate triples written last, per object

    def reset(self) -> None:
        """Build (or reset) the simulated scene to its fixed initial state and let it settle."""
        from affordkb.sim.env import make_env

        if self.env is None:
            self.env = make_env(self.layout)
        else:
            self.env.reset()
        self.env.settle()
        self.tracked = None  # a new episode: the tracks start again

    def perceive(self, target: str | None = None, time_s: float = 0.0, held: str | None = None) -> SceneGraph:
        """Render the camera, build the scene graph and write it (as a diff) into the scene's graph.

        `target` is the object about to be grasped and `held` the one in the hand (risk edges go from it,
        and it is written as held: akb:holds).
        """
        from affordkb.sim.camera import Cameras

        if self.env is None:
            self.reset()
        if self.cameras is None:
            self.cameras = Cameras(self.env, width=self.size, height=self.size)
        self.frame = frame_from_sim(self.cameras.render(self.camera), time=time_s)
        self.graph = self.builder.build(self.frame, target=target, held=held)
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
        """Plan a grasp. Geometry comes from the simulator's models at their true poses (pose estimation is a
        later stage); the object's category, parts and the knowledge come from the scene graph. `veto` rules
        candidates out beyond the planner's checks (see GraspPlanner.plan; a replan passes the monitor's)."""
        from affordkb.sim.poses import object_geometry, scene_geometries

        target = object_geometry(self.env, obj)
        # The hand opens fully before it closes on the object (as Skills.pick does): check that motion.
        checker = CollisionChecker.from_geometries(scene_geometries(self.env), self.env.layout.table_top,
                                                   preshape=False)
        return self.planner.plan(self.scene, task, target, checker, method, veto=veto), target, checker

    # -- execution: the executive (affordkb.execution) on this scene ------------------------------------
    def executive(self) -> Executive:
        """An executive on this scene, holding its live Skills and monitors. Made per call: one kept here
        would hold the pipeline's methods, tying the pipeline and its environment into a reference cycle
        that only the garbage collector frees (an environment's GL context is better freed when it goes)."""
        ex = Executive(self.env, reset=self.reset, perceive=self.perceive, plan=self.plan, monitor=self.monitor,
                       table_top=self.layout.table_top)
        ex.skills, ex.monitors = self.skills, self.monitors
        return ex

    def monitor(self, obj: str, *, noise=None, every: int = 1, allow: Iterable[str] = ()) -> ExecutionMonitor:
        """An execution monitor of `obj` on this scene: its graph in the store, the poses of `self.poses` (the
        simulator's, or the tracker's), the scene graph perceived last (see
        :class:`~affordkb.execution.monitor.ExecutionMonitor`)."""
        if self.poses == "tracker":
            poses = self.tracked_poses()
        else:
            from affordkb.sim.poses import SimPoses

            poses = SimPoses(self.env)
        return ExecutionMonitor(StoreKB(self.writer, self.engine), poses, obj,
                                scene_graph=lambda: self.graph, noise=noise, every=every, allow=allow)

    def tracked_poses(self):
        """This episode's pose tracker on the camera (made on first use, initialised on a first frame): one track
        per object, model-based from the objects' meshes exported once to files; estimates go into the scene's
        graph as akb:PoseEstimate nodes."""
        if self.tracked is None:
            import tempfile

            from affordkb.perception.sources import frame_from_sim
            from affordkb.pose.meshes import export_meshes
            from affordkb.pose.reference import MeshRegistry
            from affordkb.pose.source import TrackedPoses
            from affordkb.sim.camera import Cameras

            if self.env is None:
                self.reset()
            if self.cameras is None:
                self.cameras = Cameras(self.env, width=self.size, height=self.size)
            if self._meshes is None:
                self._meshes = tempfile.TemporaryDirectory(prefix="affordkb-meshes-")
                export_meshes(self.layout.models, self._meshes.name)
            registry = MeshRegistry(self.kb, [f"{self._meshes.name}/meshes.ttl"])
            cats = {m.name: AKB[m.category] for m in self.layout.models}
            refs = {n: registry.reference(n, cats[n]) for n in self.layout.names}
            cameras, detector, data = self.cameras, self.builder.detector, self.env.sim.data

            def look(t: float):
                frame = frame_from_sim(cameras.render(self.camera), time=t)
                return frame, detector.detect(frame)

            self.tracked = TrackedPoses.start(refs, look, lambda: float(data.time),
                                              symmetries={n: registry.symmetry(cats[n]) for n in refs},
                                              on_estimate=self._write_estimate)
        return self.tracked

    def _write_estimate(self, estimate) -> None:
        """Replace the object's akb:PoseEstimate in the scene's graph (once the scene graph knows the object)."""
        from affordkb.pose.kb import estimate_triples

        if self.graph is None or estimate.name not in {o.name for o in self.graph.objects}:
            return  # the shapes want the estimated object typed in the scene: not yet perceived
        new = estimate_triples(estimate)
        old = [t for t in self._estimates.get(estimate.name, []) if t in self.writer.current]
        self.writer.commit([t for t in new if t not in old], [t for t in old if t not in new], source="tracker")
        self._estimates[estimate.name] = new

    def execute(self, plan: GraspPlan, attempts: int = 5, callback=None, monitor: bool = True, prepare=None,
                max_replans: int = 3, disturbances=()) -> Execution:
        """Pick with the ranked grasps in turn: an unreachable or failed grasp resets the scene and tries the
        next one (at most `attempts`).

        Args:
            callback: A Skills step callback of the caller's, called every control step before the monitor.
            monitor: Run the execution monitor (execution.monitor): a trigger stops the skill, the hand rises
                to the safe height, the scene is perceived again and planned again (GraspPlanner, same task
                and method) from where things are now, and the pick continues with the new plan's best grasp
                (at most `max_replans` times per attempt; one more trigger fails the attempt).
            prepare: `prepare(skills) -> Outcome`, run after each reset, before that attempt's pick (not
                before the first attempt: the caller has prepared the scene it planned in), e.g. opening
                a door; a failed prepare fails the attempt.
            disturbances: execution.disturbances objects: step callbacks (Push, re-armed at each attempt; its
                step counts from the attempt's start), PoseNoise (on the monitor's poses), ArmError (on the
                commanded grasp).

        After a successful execute the object is held and lifted and `self.skills` is the live Skills, its
        callback `callback` again (the pick's monitor and disturbances are off it).
        """
        ex = self.executive()
        try:
            return ex.execute(plan, attempts, callback, monitor, prepare, max_replans, disturbances)
        finally:
            self.skills, self.monitors = ex.skills, ex.monitors

    def retreat(self, skills, mon=None, held: bool = False):
        """Straight up until the grip site is `safe_height` above the table and `clearance_above` above every
        neighbour (at most `max_height` above the table; the monitor paused); from a side approach, back
        along the approach first."""
        return self.executive().retreat(skills, mon, held)

    def carry(self, obj: str, action, monitor: bool = True, max_replans: int = 3, disturbances=(),
              allow=()):
        """Run `action(skills) -> Outcome` on the held object (after a successful execute) under the monitor.

        `action` is e.g. ``lambda sk: sk.put_in(obj, host)`` or ``lambda sk: sk.place_object(obj, pos)``;
        `allow` names what the object may come near by design (the host it goes into or onto), else the
        monitor would stop every placement as it arrives.

        What "replan" means for a carry: on a trigger the action stops, the hand rises straight up to the
        safe height (execution/params.json monitor.safe_height above the table), the scene is perceived again
        (with the object held) and the action runs again from there, so its straight path now starts
        above what was in the way. At most `max_replans` times; one more trigger fails with ABORTED.
        The outcome's detail holds "replans" and "triggers". Of `disturbances`, pushes and pose noise
        apply (a push that already fired in the pick does not fire again); an ArmError acts on grasps only.
        """
        return self.executive().carry(obj, action, monitor, max_replans, disturbances, allow)
