"""One scene end to end: simulate, perceive, write the scene graph, plan a grasp, execute it.

The demo, `affordkb plan` and the task runs share this; each step is a method so that a caller can stop
after any of them (plan without executing, perceive without planning).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from affordkb.grasp.collision import CollisionChecker
from affordkb.grasp.geometry import ObjectGeometry
from affordkb.grasp.plan import GraspPlan
from affordkb.grasp.planner import GraspPlanner
from affordkb.kb.engine import PrologEngine, shared_engine
from affordkb.kb.namespace import AKB
from affordkb.kb.store import Store, knowledge_graph
from affordkb.perception.scene_graph import SceneGraph, SceneGraphBuilder, SceneWriter
from affordkb.perception.sources import frame_from_sim

ROBOT_BASE = np.array([-0.56, 0.0, 0.912])  # robosuite's Panda base in the table arena


@dataclass
class Execution:
    """What happened when the Panda executed a plan."""

    success: bool
    attempts: int
    grasp_id: int | None
    part: str | None
    reason: str
    slip_mm: float | None = None
    slip_deg: float | None = None
    grip_force: float | None = None
    lifted_cm: float | None = None
    log: list[str] = field(default_factory=list)


class Pipeline:
    """A built-in scene with its knowledge base, perception and planner."""

    def __init__(self, scene: str, seed: int = 0, engine: PrologEngine | None = None, store: Store | None = None,
                 encoder: str = "auto", camera: str = "agentview", size: int = 256, layout=None,
                 target: str | None = None) -> None:
        """`scene` names a built-in scene, or, with `layout` given, only the scene's graph in the store."""
        from affordkb.sim.builtin import builtin_scene

        self.scene, self.seed, self.camera, self.size = scene, seed, camera, size
        if layout is None:
            self.layout, self.target = builtin_scene(scene, seed)
        else:
            self.layout, self.target = layout, target
        self.engine = engine or shared_engine()
        self.store = store or Store(engine=self.engine)
        self.kb = knowledge_graph()
        self.builder = SceneGraphBuilder(self.kb, encoder=encoder, robot_base=ROBOT_BASE)
        self.writer = SceneWriter(self.store, scene)
        self.planner = GraspPlanner(self.engine)
        self.env = None
        self.cameras = None  # one offscreen renderer per environment, made on the first render
        self.frame = None
        self.graph: SceneGraph | None = None

    def reset(self) -> None:
        """Build (or reset) the simulated scene to its fixed initial state and let it settle."""
        from affordkb.sim.env import make_env

        if self.env is None:
            self.env = make_env(self.layout)
        else:
            self.env.reset()
        self.env.settle()

    def perceive(self, target: str | None = None, time_s: float = 0.0) -> SceneGraph:
        """Render the camera, build the scene graph and write it (as a diff) into the scene's graph."""
        from affordkb.sim.camera import Cameras

        if self.env is None:
            self.reset()
        if self.cameras is None:
            self.cameras = Cameras(self.env, width=self.size, height=self.size)
        self.frame = frame_from_sim(self.cameras.render(self.camera), time=time_s)
        self.graph = self.builder.build(self.frame, target=target)
        self.writer.write(self.graph)
        return self.graph

    def find(self, category) -> str:
        """The perceived object of a category (IRI or local name), asked of the knowledge base."""
        cls = category if str(category).startswith("http") else str(AKB[str(category)])
        rows = self.engine.query(f"instance_of(O, '{cls}'), object(O)", scene=self.scene, limit=10).rows
        if not rows:
            raise LookupError(f"no perceived object of category {cls.split('#')[-1]} in scene {self.scene}")
        return str(rows[0]["O"]).split("#")[-1]

    def plan(self, task: str, obj: str, method: str = "full") -> tuple[GraspPlan, ObjectGeometry, CollisionChecker]:
        """Plan a grasp. Geometry comes from the simulator's models at their true poses (pose estimation is a
        later stage); the object's category, parts and the knowledge come from the scene graph."""
        target = ObjectGeometry.from_sim(self.env, obj)
        # The hand opens fully before it closes on the object (as Skills.pick does): check that motion.
        checker = CollisionChecker.from_env(self.env, preshape=False)
        return self.planner.plan(self.scene, task, target, checker, method), target, checker

    def execute(self, plan: GraspPlan, attempts: int = 5, callback=None) -> Execution:
        """Pick with the ranked grasps in turn: an unreachable or failed grasp resets the scene and tries the
        next one (at most `attempts`)."""
        from affordkb.kb.params import param
        from affordkb.sim import measure
        from affordkb.sim.gripper import force_limited_grip
        from affordkb.sim.skills import Pose, Skills

        log = []
        if not plan.ranked:
            return Execution(False, 0, None, None, "no acceptable grasp", log=["no acceptable grasp to execute"])
        last = "no attempt"
        for i, c in enumerate(plan.ranked[:attempts], 1):
            if i > 1:
                self.reset()
            z0 = float(self.env.object_pose(plan.object)[0][2])
            skills = Skills(self.env, callback=callback)
            t0 = time.perf_counter()
            # A force-limited grip: the position servo would squeeze a thin handle far less than a body.
            with force_limited_grip(self.env, param("grip_force")):
                out = skills.pick(plan.object, Pose(c.pose[:3, 3].copy(), c.pose[:3, :3].copy()))
                held = measure.grasp_held(self.env, plan.object)
                lifted = (float(self.env.object_pose(plan.object)[0][2]) - z0) * 100
                force = measure.grip_force(self.env, plan.object).mean
            log.append(f"attempt {i}: grasp {c.id} on the {c.part}: {out.reason.value} "
                       f"({out.steps} control steps, {time.perf_counter() - t0:.1f} s), lifted {lifted:.1f} cm")
            last = out.reason.value
            if out.ok and held:
                slip = out.detail.get("slip")
                return Execution(True, i, c.id, c.part, "ok", slip and slip.max_mm, slip and slip.max_deg,
                                 force, lifted, log)
        return Execution(False, min(attempts, len(plan.ranked)), None, None, last, log=log)
