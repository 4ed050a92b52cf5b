"""One scene end to end: simulate, perceive, write the scene graph, plan a grasp, execute it.

The demo, `affordkb plan` and the task runs share this; each step is a method so that a caller can stop
after any of them (plan without executing, perceive without planning). It composes the layers below:
the simulator (``sim``), perception, the knowledge base, the planner (``grasp``) and the executive with its
monitor (``execution``).
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from affordkb.execution.executive import Execution, Executive
from affordkb.execution.knowledge import StoreKB
from affordkb.execution.monitor import ExecutionMonitor
from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.grasp.plan import GraspPlan
from affordkb.kb.engine import PrologEngine
from affordkb.kb.namespace import AKB
from affordkb.kb.store import Store
from affordkb.perceived_scene import PerceivedScene
from affordkb.perception.scene_graph import SceneGraph, SceneGraphBuilder
from affordkb.perception.sources import frame_from_sim
from affordkb.sim.params import ROBOT_BASE

PERCEPTION_MODES = ("perceived", "oracle")
POSE_SOURCES = ("oracle", "tracker")


class Pipeline(PerceivedScene):
    """A built-in scene with its knowledge base, perception, planner and executive."""

    def __init__(self, scene: str, seed: int = 0, engine: PrologEngine | None = None, store: Store | None = None,
                 encoder: str = "auto", camera: str = "agentview", size: int = 256, layout=None,
                 target: str | None = None, builder: SceneGraphBuilder | None = None,
                 perception: str = "perceived", poses: str | None = None) -> None:
        """`scene` names a built-in scene, or, with `layout` given, only the scene's graph in the store.
        `builder` shares a scene-graph builder (its language model takes seconds to load) across pipelines.

        `perception` is "perceived" (the default) or "oracle". Perceived: the camera's depth and the detector's
        masks carry the sensor's noise, the planner plans on the perceived geometry (completed observed points,
        their centre of mass, the fitted table), the monitor's poses come from the pose tracker, "held" from the
        gripper's width and force, and the environment refuses every other read of its state
        (:mod:`affordkb.sim.oracle`). Oracle: all of these from the simulator's state, for ablations.
        `poses` overrides where the monitor's poses come from: "oracle" (the simulator) or "tracker"
        (:class:`~affordkb.pose.source.TrackedPoses`)."""
        if perception not in PERCEPTION_MODES:
            raise ValueError(f"unknown perception mode {perception!r}; known: {', '.join(PERCEPTION_MODES)}")
        poses = poses or ("tracker" if perception == "perceived" else "oracle")
        if poses not in POSE_SOURCES:
            raise ValueError(f"unknown pose source {poses!r}; known: {', '.join(POSE_SOURCES)}")
        if perception == "perceived" and poses == "oracle":
            raise ValueError("a perceived run cannot take its poses from the simulator (poses='oracle'): the guard "
                             "refuses the reads; use perception='oracle', or poses='tracker'")
        self.perception = perception
        from affordkb.sim.builtin import builtin_scene

        self.seed, self.camera, self.size = seed, camera, size
        if layout is None:
            self.layout, self.target = builtin_scene(scene, seed)
        else:
            self.layout, self.target = layout, target
        super().__init__(scene, engine, store, builder, encoder, robot_base=ROBOT_BASE)
        self.env = None
        self.cameras = None  # one offscreen renderer per environment, made on the first render
        self.skills = None  # the live Skills after execute (the object held), for carry and the caller
        self.monitors: list[ExecutionMonitor] = []  # the execution monitors of the last execute and carries since
        self.poses = poses
        self.tracked = None  # the TrackedPoses of this episode (poses="tracker"), made by the first monitor
        self._meshes = None  # the scene's object meshes, exported once (what a user registers as CAD files)
        self._estimates: dict[str, list] = {}  # the PoseEstimate triples written last, per object
        self._detector = None  # perceived runs: the sim detector with segmentation noise
        self._streams: dict[tuple[str, int], object] = {}  # the tracker's own cameras and detector
        self._episode = 0  # resets so far
        self._graph_episode = -1  # the episode the last scene graph was perceived in
        self._identified_episode = -1  # the episode env.judged_names was paired in
        self._initial_graph = None  # the first look at the scene's initial state (episode 1)

    def reset(self) -> None:
        """Build (or reset) the simulated scene to its fixed initial state and let it settle."""
        from affordkb.sim.env import make_env

        if self.env is None:
            self.env = make_env(self.layout)
            # The guard (sim.oracle): from here on only the judge and the experimenter read the simulator's state.
            self.env.perceived_run = self.perception == "perceived"
        else:
            self.env.reset()
        self.env.settle()
        self.tracked = None  # a new episode: the tracks start again
        self._episode += 1  # and the scene graph perceived before it is of the old one

    def perceive(self, target: str | None = None, time_s: float = 0.0, held: str | None = None) -> SceneGraph:
        """Render the camera, build the scene graph and write it (as a diff) into the scene's graph.

        `target` is the object about to be grasped and `held` the one in the hand (risk edges go from it,
        and it is written as held: akb:holds).
        """
        if self.env is None:
            self.reset()
        frame = frame_from_sim(self.camera_rig().render(self.camera), time=time_s)
        expect = self.expectations(held) if self.perception == "perceived" else ()
        self._graph_episode = self._episode
        graph = self.perceive_frame(frame, target=target, held=held, detector=self.detector(), expect=expect)
        if self._initial_graph is None and self._episode == 1:
            self._initial_graph = graph
        if self.perception == "perceived":
            self._identify(graph)
        return graph

    def _identify(self, graph: SceneGraph) -> None:
        """The judge notes which simulated object each perceived one is (sim.identity): perception's names are its
        own, and what the judge measures of "mug0" it must measure on the mug the robot saw as mug0."""
        from affordkb.sim.identity import identify
        from affordkb.sim.oracle import outside

        seen = [(o.name, str(o.category).split("#")[-1], np.median(o.points, axis=0)) for o in graph.objects]
        with outside("the judge: which simulated object each perceived one is"):
            names = identify(self.env, seen)
        # Within an episode a look that misses an object (held, hidden) keeps the pairing an earlier look made.
        kept = {} if self._identified_episode != self._episode else {
            k: v for k, v in self.env.judged_names.items() if k not in names and v not in names.values()}
        self.env.judged_names, self._identified_episode = {**kept, **names}, self._episode

    def expectations(self, held: str | None = None) -> list:
        """What the robot expects to see, by name (perception.association): each object of this episode's last
        scene graph (before a first look in a new episode: of the first look at the initial state) where that
        graph showed it (the one held, at the hand), and each object the scene's description tells of (the task's
        objects, not the distractors) in the region it puts it in."""
        from affordkb.kb.params import params
        from affordkb.perception.association import Expected, point

        gates = params()
        out, seen = [], set()
        # A new episode starts from the scene's fixed initial state: until it is looked at, what is expected is
        # what the first look at that state showed. Numbered afresh, the mug planned for as mug0 could be
        # another mug after a reset, and the judge would measure that one (the demo's seeds 34 and 50).
        last = self.graph if self.graph is not None and self._graph_episode == self._episode else self._initial_graph
        if last is not None:
            for o in last.objects:
                # Where its points lay, as a detection is placed (association.centroid), not its box's centre.
                at = self._hand_position() if o.name == held else np.median(o.points, axis=0)
                out.append(point(o.name, o.category, at, gates["association_gate"]))
                seen.add(o.name)
        for t in self.layout.told:
            if t.name not in seen:
                out.append(Expected(t.name, AKB[t.category], t.lo, t.hi, gates["association_region_gate"]))
        return out

    def _hand_position(self):
        """The grip site's position: the robot's own end-effector pose, which it may read."""
        from affordkb.sim.arm import grip_site

        return self.env.sim.data.site_xpos[grip_site(self.env)].copy()

    def use_perception(self, mode: str) -> None:
        """Switch the perception mode (see the constructor) for what comes next: perceive again before planning."""
        if mode not in PERCEPTION_MODES:
            raise ValueError(f"unknown perception mode {mode!r}; known: {', '.join(PERCEPTION_MODES)}")
        if mode == self.perception:
            return
        self.perception, self.poses = mode, "tracker" if mode == "perceived" else "oracle"
        self.cameras, self._detector, self.tracked = None, None, None  # made again, with or without noise
        self._initial_graph = None  # of the other mode: the names after a reset are numbered afresh
        self._streams = {}
        if self.env is not None:
            self.env.perceived_run = mode == "perceived"

    def camera_rig(self, stream: int = 0):
        """The environment's cameras (one offscreen renderer), made once; in a perceived run depth is noisy, with
        a noise stream of its own per user (0: perception, 1: the pose tracker)."""
        from affordkb.sim.camera import Cameras
        from affordkb.sim.depth_noise import DepthNoise

        if stream == 0:
            if self.cameras is None:
                noise = DepthNoise.from_settings() if self.perception == "perceived" else None
                self.cameras = Cameras(self.env, width=self.size, height=self.size, depth_noise=noise, seed=self.seed)
            return self.cameras
        key = ("cameras", stream)
        if key not in self._streams:
            noise = DepthNoise.from_settings() if self.perception == "perceived" else None
            self._streams[key] = Cameras(self.env, width=self.size, height=self.size, depth_noise=noise,
                                         seed=self.seed * 1000 + stream)
        return self._streams[key]

    def detector(self, stream: int = 0):
        """The scene graph's detector: the builder's, or in a perceived run the sim detector with segmentation
        noise (seeded by the scene's seed, so that a trial sees the same masks whichever worker runs it; a
        stream of its own per user, as for the cameras)."""
        if self.perception != "perceived" or getattr(self.builder.detector, "name", "") != "sim":
            return self.builder.detector
        from affordkb.perception.detectors.sim import SegmentationNoise, SimDetector

        if stream == 0:
            if self._detector is None:
                self._detector = SimDetector(noise=SegmentationNoise.from_settings(), seed=self.seed, anonymous=True)
            return self._detector
        key = ("detector", stream)
        if key not in self._streams:
            self._streams[key] = SimDetector(noise=SegmentationNoise.from_settings(), seed=self.seed * 1000 + stream,
                                             anonymous=True)
        return self._streams[key]

    def scene_geometry(self) -> tuple[dict[str, ObjectGeometry], float]:
        """Every object's geometry and the table's height, as the run's perception mode has them: perceived
        (see :class:`~affordkb.perceived_scene.PerceivedScene`), or the simulator's models at their true poses."""
        if self.perception == "oracle":
            from affordkb.sim.poses import scene_geometries

            return scene_geometries(self.env), self.env.layout.table_top
        return super().scene_geometry()

    def grip_knowledge(self, obj: str):
        """Perceived (see PerceivedScene); oracle: the simulator's mass and centre of mass (the friction is the KB's
        prior in both modes: a material's, not the trial's drawn friction factor)."""
        know = super().grip_knowledge(obj)
        if self.perception != "oracle":
            return know
        import dataclasses

        from affordkb.sim.poses import object_geometry, object_mass

        return dataclasses.replace(know, mass=object_mass(self.env, obj),
                                   centre_of_mass=object_geometry(self.env, obj).com)

    def support(self):
        """The perceived table, or where no table is in view (a camera inside a cabinet's front), the workcell's
        calibrated table height: the layout's, a fixed fact of the cell like the robot's base, not state."""
        import logging

        from affordkb.perception.completion import SupportPlane

        seen = super().support()
        if seen is not None:
            return seen
        logging.getLogger(__name__).info("no table in view: planning on the workcell's calibrated table height")
        return SupportPlane(z=float(self.layout.table_top))

    def self_margin(self) -> float:
        """0 for the simulator's exact models (oracle); the perceived hull's error otherwise."""
        return 0.0 if self.perception == "oracle" else super().self_margin()

    def min_part_samples(self) -> int:
        """By area alone on the simulator's whole models (oracle); a floor per part on perceived ones."""
        return 0 if self.perception == "oracle" else super().min_part_samples()

    # -- execution: the executive (affordkb.execution) on this scene ------------------------------------
    def executive(self) -> Executive:
        """An executive on this scene, holding its live Skills and monitors. Made per call: one kept here
        would hold the pipeline's methods, tying the pipeline and its environment into a reference cycle
        that only the garbage collector frees (an environment's GL context is better freed when it goes)."""
        table_top = self.layout.table_top if self.perception == "oracle" else self.support().z
        ex = Executive(self.env, reset=self.reset, perceive=self.perceive, plan=self.plan, monitor=self.monitor,
                       table_top=table_top, grip=self.grip_force)
        ex.skills, ex.monitors = self.skills, self.monitors
        return ex

    def monitor(self, obj: str, *, noise=None, every: int = 1, allow: Iterable[str] = ()) -> ExecutionMonitor:
        """An execution monitor of `obj` on this scene: its graph in the store, the poses of `self.poses` (the
        simulator's, or the tracker's), the scene graph perceived last (see
        :class:`~affordkb.execution.monitor.ExecutionMonitor`)."""
        if self.poses == "tracker":
            poses = self.tracked_poses(need=obj)
        else:
            from affordkb.sim.poses import SimPoses

            poses = SimPoses(self.env)
        mon = ExecutionMonitor(StoreKB(self.writer, self.engine), poses, obj,
                               scene_graph=lambda: self.graph, noise=noise, every=every, allow=allow)
        for w in self.watchers:
            mon = w.watch(mon)
        return mon

    def tracked_poses(self, need: str | None = None):
        """This episode's pose tracker on the camera (made on first use, initialised on a first frame): one track
        per object, model-based from the objects' meshes exported once to files; estimates go into the scene's
        graph as akb:PoseEstimate nodes. ``need``: an object the tracker must track (the one a monitor watches);
        a tracker started on a look that missed it starts again on a new look."""
        if self.tracked is not None and need is not None and need not in self.tracked.trackers:
            self.tracked = None
        if self.tracked is None:
            import tempfile

            from affordkb.perception.sources import frame_from_sim
            from affordkb.pose.meshes import export_meshes
            from affordkb.pose.reference import MeshRegistry
            from affordkb.pose.source import TrackedPoses

            if self.env is None:
                self.reset()
            if self._meshes is None:
                self._meshes = tempfile.TemporaryDirectory(prefix="affordkb-meshes-")
                export_meshes(self.layout.models, self._meshes.name)
            from affordkb.perception.scene_graph import exclusive_masks

            registry = MeshRegistry(self.kb, [f"{self._meshes.name}/meshes.ttl"])
            # What is tracked is what perception saw, with the category it grounded: the last scene graph, when it
            # is of this episode, else (a new attempt after a reset) what the robot sees when it looks again now.
            # Each is registered to the mesh file of its instance or category.
            # A missed detection (the detector's noise) is looked for again, as a robot looks again before it acts.
            from affordkb.pose.params import pose_params

            for _ in range(1 + pose_params().source.look_again):
                stale = self.graph is None or self._graph_episode != self._episode
                if not stale and (need is None or need in {o.name for o in self.graph.objects}):
                    break
                self.perceive(time_s=float(self.env.sim.data.time))
            seen_objects = self.graph.objects
            cats = {o.name: o.category for o in seen_objects}
            refs = {n: registry.reference(n, c) if registry.mesh_for(n, c) else None for n, c in cats.items()}
            # The tracker's own camera noise and detector noise: how often the monitor looks must not change
            # what perception sees next (every method sees the same noise).
            cameras = self.camera_rig(stream=1)
            detector, data = self.detector(stream=1), self.env.sim.data

            def look(t: float):
                frame = frame_from_sim(cameras.render(self.camera), time=t)
                return frame, exclusive_masks(detector.detect(frame), frame.shape)

            from affordkb.perception.detectors.base import Detection

            first = (self.frame, [Detection(o.label, o.mask, o.confidence, o.name, o.box) for o in seen_objects])
            self.tracked = TrackedPoses.start(refs, look, lambda: float(data.time),
                                              symmetries={n: registry.symmetry(c) for n, c in cats.items()},
                                              first=first, on_estimates=self._write_estimates,
                                              labels={o.name: o.label for o in seen_objects})
        return self.tracked

    def _write_estimates(self, estimates) -> None:
        """Replace each object's akb:PoseEstimate in the scene's graph, in one commit (objects the scene graph does
        not know yet are left out: the shapes want an estimated object typed in the scene)."""
        from affordkb.pose.kb import estimate_triples

        known = {o.name for o in self.graph.objects} if self.graph is not None else set()
        add, remove = [], []
        for estimate in estimates:
            if estimate.name not in known:
                continue
            new = estimate_triples(estimate)
            old = [t for t in self._estimates.get(estimate.name, []) if t in self.writer.current]
            add += [t for t in new if t not in old]
            remove += [t for t in old if t not in new]
            self._estimates[estimate.name] = new
        if add or remove:
            self.writer.commit(add, remove, source="tracker")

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
