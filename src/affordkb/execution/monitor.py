"""Execution monitor: eq. 2's collision risk of the manipulated object, updated in the KB every control step.

The paper: "During execution, if max_j rho_ij > tau_coll, the system triggers a replan." Each control
step the monitor

1. places every object at the pose its pose source gives (the simulator's: ground truth), optionally with
   perception pose noise;
2. scores rho_ij with perception/risk.py (eq. 2, FCL) from the object i to every neighbour j. Before the
   grasp the hand is what moves: its swept volume along the rest of the planned motion (open on the way
   in, closed on the lift) is the trajectory term, d_ij the object's distance to j. Once the object is
   held, d_ij is from the object and the hand, and the sweep looks ahead along the hand's motion;
3. writes only the risk edges whose value moved (more than risk_tolerance, or across the threshold) into
   the scene's graph (one transaction of its :class:`~affordkb.execution.knowledge.SceneKB`), as the scene
   writer's `risk_<source>_<target>` nodes, and marks the object gripped (akb:holds) when it is held
   (:mod:`affordkb.execution.edges`);
4. asks the rules: `replan_needed/2` once the object is held, `risk_exceeded/2` while the hand is still
   on its way (nothing is gripped yet, so replan_needed/2 cannot hold);
5. returns True (the skill stops) on a yes, and logs a :class:`Trigger` with the rules' reason.

Used as a Skills step callback: ``Skills(env, callback=monitor)``; no monitor = no callback.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from affordkb.execution.edges import EdgeLedger
from affordkb.execution.knowledge import SceneKB
from affordkb.execution.params import monitor_params
from affordkb.execution.poses import PoseSource
from affordkb.geometry.bodies import Body, body, convex
from affordkb.geometry.object_geometry import part_hulls
from affordkb.geometry.sweeps import sweep
from affordkb.grasp.gripper import PandaHand
from affordkb.kb.goals import Var
from affordkb.kb.namespace import AKB
from affordkb.kb.params import param
from affordkb.kb.terms import Term
from affordkb.perception.risk import RiskEdge, risk_edges
from affordkb.perception.scene_graph import SceneGraph

log = logging.getLogger(__name__)
# The pick's skills in order, each with the hand pose it ends at (see Skills.pick).
PICK_SKILLS = ("pregrasp", "approach", "close", "lift")


@dataclass(frozen=True)
class Trigger:
    """One replan the monitor asked for."""

    step: int  # control step of the Skills instance
    skill: str
    object: str
    neighbour: str
    risk: float
    threshold: float
    reason: str
    held: bool = False

    def __str__(self) -> str:
        return self.reason


@dataclass
class Write:
    """One store transaction of the monitor: the triples it added and removed."""

    step: int
    added: int
    removed: int
    edges: tuple[str, ...]  # neighbours whose edge changed


@dataclass
class _Tracked:
    """A neighbour's collision body, built once at ``pose0`` and moved since (rebuilt if a joint moves)."""

    body: Body
    pose0: np.ndarray
    joints: tuple[float, ...]
    vertices: list[np.ndarray] = field(default_factory=list)  # the pieces' vertices at pose0

    def __post_init__(self) -> None:
        # pose0 is rigid: its inverse is its transpose's, computed once (np.linalg.inv per step costs).
        r, t = self.pose0[:3, :3], self.pose0[:3, 3]
        self.inv0 = np.eye(4)
        self.inv0[:3, :3], self.inv0[:3, 3] = r.T, -r.T @ t


def compose(*callbacks: Callable | None) -> Callable:
    """One step callback that calls each in turn (all of them, every step); True if any asks to stop."""
    cbs = [c for c in callbacks if c is not None]

    def call(skills, skill: str) -> bool:
        stop = False
        for c in cbs:
            stop = bool(c(skills, skill)) or stop
        return stop
    return call


class ExecutionMonitor:
    """The closed loop of the paper's Sec. III-D as a Skills step callback.

    Args:
        kb: The scene's knowledge base: its triples, one write transaction, the rules' answers.
        poses: Where the objects are (the simulator's :class:`~affordkb.sim.poses.SimPoses`, or a tracker).
        obj: The object being picked or carried (the source of the risk edges).
        scene_graph: Returns the scene graph perceived last (None before any): what the object stands on
            or in, and which objects perception knows (only those can be edge targets). Asked now and at
            each :meth:`resync`.
        noise: A :class:`~affordkb.execution.disturbances.PoseNoise` on the perceived object poses, or None.
        every: Monitor every n-th control step (1: every step).
        allow: Objects the monitored body may come near by design (the container it is put in).

    Attributes:
        triggers: Every trigger, in order. ``triggered`` is the last step's verdict.
        steps: Control steps seen; ``checked`` of them were monitored.
        kb_seconds: Time spent in the store (validated writes, mirrored into Prolog) and in the rules.
        geometry_seconds: Time spent placing bodies and scoring eq. 2 (FCL).
        writes: One :class:`Write` per store transaction.
        enabled: False makes the callback a no-op (it still counts steps).

    Before the grasp it needs the planned pick (:meth:`set_pick`, as the executive's pick does): without a
    planned path it asks the rules only while the object is held, and looks ahead along the hand's
    measured motion (:meth:`set_free`, as the executive's carry does).
    """

    def __init__(self, kb: SceneKB, poses: PoseSource, obj: str, *,
                 scene_graph: Callable[[], SceneGraph | None] = lambda: None, noise=None, every: int = 1,
                 allow: Iterable[str] = ()) -> None:
        self.kb = kb
        self.poses = poses
        self.scene_graph = scene_graph
        self.obj = obj
        self.noise = noise
        self.every = max(1, int(every))
        self.enabled = True
        self.hand = PandaHand.load()
        self.p = monitor_params()
        self.tol = param("risk_tolerance")
        self.triggers: list[Trigger] = []
        self.writes: list[Write] = []
        self.triggered = False
        self.steps = self.checked = 0
        self.kb_seconds = self.geometry_seconds = 0.0
        self.step_kb_seconds: list[float] = []  # per monitored step
        self.waypoints: list[tuple[str, np.ndarray]] = []
        self.held = False
        self.last_edges: list[RiskEdge] = []
        self._phase = 0
        self._prev_hand: np.ndarray | None = None
        self._segments: dict[tuple[int, int, bool], tuple[list[np.ndarray], list]] = {}
        self._closed: float | None = None
        graph = scene_graph()
        supports = {b for a, prop, b in (graph.relations if graph is not None else ())
                    if a == obj and prop in (AKB.on, AKB["in"], AKB.inside)}
        self.exclude = frozenset(supports | set(allow))
        self._tracked: dict[str, _Tracked] = {}
        self._obj_body: _Tracked | None = None
        self.threshold = self._threshold()
        self.ledger = EdgeLedger(obj, self.threshold, self.tol)
        self.resync()

    # -- set-up ------------------------------------------------------------------------------------
    def _threshold(self) -> float:
        rows = self.kb.ask("collision_threshold", self.obj, Var("T"))
        return float(rows[0]["T"]) if rows else param("tau_coll")

    def resync(self) -> None:
        """Take the KB's current risk edges and grip, and the objects perception knows (after a perception write)."""
        # Only objects the scene graph knows can be edge targets (the shapes want a typed object), and what
        # it knows changes when the scene is perceived again (a pushed object may be hidden by the hand).
        graph = self.scene_graph()
        names = self.poses.names
        perceived = {o.name for o in graph.objects} if graph is not None else set(names)
        self.neighbours = sorted(n for n in names if n != self.obj and n in perceived)
        # From the store, not the scene writer: an earlier monitor (the pick's, before the carry's) wrote too.
        self.ledger.load(self.kb.triples())

    def set_pick(self, grasp: np.ndarray, standoff: float, lift: float, width: float | None = None) -> None:
        """The planned pick path (4x4 grip-site poses) whose rest the hand's swept volume covers.

        The hand opens fully on the way in and lifts closed on the object (`width` wide), as the planner
        checks it.
        """
        pre = grasp.copy()
        pre[:3, 3] -= standoff * grasp[:3, 2]
        up = grasp.copy()
        up[:3, 3] += (0.0, 0.0, lift)
        self.waypoints = [("pregrasp", pre), ("approach", grasp), ("close", grasp), ("lift", up)]
        self._closed = None if width is None else width + self.hand.clearance
        self._phase = 0
        self._segments.clear()

    def set_free(self) -> None:
        """No planned path: the swept volume looks ahead along the hand's measured motion."""
        self.waypoints = []
        self._segments.clear()

    def would_flag(self, grasp: np.ndarray, standoff: float, lift: float, width: float | None = None) -> list[str]:
        """The neighbours on which this planned pick (as :meth:`set_pick` takes it), started from where things
        are now, would raise the risk above the threshold: the monitor's own check, dry.

        For the replanner: the planner's collision check and eq. 2 are different tests (a neighbour 1 cm
        from the object exceeds tau_coll with no path at all), so a grasp the planner finds clear can be
        one the monitor stops again at once. Nothing is written and the rules are not asked:
        risk_exceeded/2 compares the same largest risk, rounded as it is written, with the same threshold.
        Under pose noise it sees noisy poses, as the monitor does (and draws from the same noise).
        """
        saved = self.waypoints, self._phase, self._closed, self._segments
        self._segments = {}  # the running pick's swept segments stay cached for it
        try:
            self.set_pick(grasp, standoff, lift, width)
            edges = self._edges([pose for _name, pose in self.waypoints], held=False, live=False)
        finally:
            self.waypoints, self._phase, self._closed, self._segments = saved
        return sorted(e.target for e in edges if round(e.risk, 3) > self.threshold)

    # -- the callback --------------------------------------------------------------------------------
    def __call__(self, skills, skill: str) -> bool:
        self.steps += 1
        self.triggered = False
        if not self.enabled or self.steps % self.every:
            return False
        self.checked += 1
        t0 = time.perf_counter()
        hand = self._hand_pose(skills)
        held = skills.holds(self.obj)
        edges = self._score(hand, held, skill, skills.control_freq)
        t1 = time.perf_counter()
        # Without a planned pick, an object out of the hand is not being manipulated: write, do not ask.
        reason = self._kb_step(edges, held, skills.steps, ask=held or bool(self.waypoints))
        t2 = time.perf_counter()
        self.geometry_seconds += t1 - t0
        self.kb_seconds += t2 - t1
        self.step_kb_seconds.append(t2 - t1)
        self.held, self.last_edges = held, edges
        if reason is None:
            return False
        target, risk, threshold = reason
        which = "tau_coll" if threshold == param("tau_coll") else "its akb:collisionThreshold"
        text = (f"max risk {risk:.2f} on {self.obj} towards {target} exceeds {which} {threshold:.2f} "
                f"({'held' if held else 'hand approaching'}, {skill}, step {skills.steps})")
        self.triggers.append(Trigger(skills.steps, skill, self.obj, target, risk, threshold, text, held))
        log.info("replan trigger: %s", text)
        self.triggered = True
        return True

    def top(self) -> float:
        """The highest point of any neighbour where it is now (world z, m)."""
        return max((self._track(n).hi[2] for n in self.neighbours), default=-np.inf)

    @property
    def kb_ms_per_step(self) -> float:
        return 1e3 * self.kb_seconds / max(1, self.checked)

    # -- geometry ---------------------------------------------------------------------------------------
    def _hand_pose(self, skills) -> np.ndarray:
        cur = skills.current_pose()
        t = np.eye(4)
        t[:3, :3], t[:3, 3] = cur.rot, cur.pos
        return t

    def _perceived(self, name: str) -> np.ndarray:
        t = self.poses.pose(name)
        return self.noise.perturb(t) if self.noise is not None else t

    def _track(self, name: str) -> Body:
        """The neighbour's body where it is (perceived) now: moved, or rebuilt when one of its joints moved."""
        joints = tuple(round(q, 3) for q in self.poses.joints(name))
        tr = self._tracked.get(name)
        pose = self._perceived(name)
        if tr is None or tr.joints != joints:
            geom = self.poses.geometry(name)
            true = self.poses.pose(name)
            tr = _Tracked(body(name, part_hulls(geom)), true, joints)
            self._tracked[name] = tr
        tr.body.move(pose @ tr.inv0)
        return tr.body

    def _hand_pieces(self, pose: np.ndarray, gap: float) -> list[np.ndarray]:
        return list(self.hand.corners(pose, gap))

    def _monitored(self) -> Body:
        """The body whose distance to each neighbour is d_ij of eq. 2: the object i, held or not.

        The hand enters eq. 2 through its swept volume (the trajectory term), not its distance: at a
        grasp in clutter the palm stands within a centimetre of neighbours on paths the planner found
        clear, and rho exceeds tau_coll below 1.1 cm (exp(-20 d) > 0.8), so the hand's distance would
        stop every such pick.
        """
        return self._track_object()

    def _track_object(self) -> Body:
        if self._obj_body is None:
            geom = self.poses.geometry(self.obj)
            verts = part_hulls(geom)
            self._obj_body = _Tracked(body(self.obj, verts), self.poses.pose(self.obj), (), verts)
        tr = self._obj_body
        tr.body.move(self._perceived(self.obj) @ tr.inv0)
        return tr.body

    def _object_vertices(self) -> list[np.ndarray]:
        """The object's pieces where it is now (true pose: it moves with the hand that carries it)."""
        tr = self._obj_body if self._obj_body is not None else None
        if tr is None:
            self._track_object()
            tr = self._obj_body
        delta = self.poses.pose(self.obj) @ tr.inv0
        return [v @ delta[:3, :3].T + delta[:3, 3] for v in tr.vertices]

    def _path(self, hand: np.ndarray, skill: str, control_freq: float) -> list[np.ndarray]:
        """The hand's poses from now to the end of the planned motion (or a short look-ahead)."""
        if self.waypoints:
            names = [n for n, _ in self.waypoints]
            if skill in names and names.index(skill) >= self._phase:
                self._phase = names.index(skill)
            ahead = [p for _n, p in self.waypoints[self._phase:]]
            if self._phase == 0:
                # On the way to the pre-grasp (from above, or in joint space when the arm reconfigures) the
                # hand's path is not the planner's: the planned approach and lift are what it checked.
                return ahead
            return [hand] + ahead
        prev, self._prev_hand = self._prev_hand, hand
        if prev is None:
            return [hand]
        ahead = hand.copy()
        steps = self.p.lookahead_s * control_freq
        ahead[:3, 3] += (hand[:3, 3] - prev[:3, 3]) * steps
        return [hand, ahead]

    def _sweep(self, path: list[np.ndarray], closed_from: int, held: bool, live: bool = True) -> Body | None:
        """The hand swept along the path, open, and closed from segment `closed_from` on (the lift); a held
        object is swept with it (translated with the hand). One convex hull per piece and segment."""
        verts: list[np.ndarray] = []
        if held and len(path) > 1:
            now = self._object_vertices()
            for a, b in zip(path, path[1:]):
                move = b[:3, 3] - path[0][:3, 3]
                if np.linalg.norm(b[:3, 3] - a[:3, 3]) >= self.p.still_m:
                    start = a[:3, 3] - path[0][:3, 3]
                    verts += [np.vstack([v + start, v + move]) for v in now]
        hulls = [convex(v) for v in verts]
        for i, (a, b) in enumerate(zip(path, path[1:])):
            gap = self.hand.usable_opening if i < closed_from or self._closed is None else self._closed
            if np.linalg.norm(a[:3, 3] - b[:3, 3]) < self.p.still_m:
                continue
            key = (i, len(path), live)
            # Segments between planned waypoints do not change; only one from the hand (live) does.
            fixed = i > 0 or not live
            if fixed and key in self._segments:
                seg_v, seg_h = self._segments[key]
            else:
                seg_v = [np.vstack([ca, cb]) for ca, cb in zip(self._hand_pieces(a, gap), self._hand_pieces(b, gap))]
                seg_h = [self._swept(v) for v in seg_v]
                if fixed:
                    self._segments[key] = (seg_v, seg_h)
            verts += seg_v
            hulls += seg_h
        if not verts:
            return None
        allv = np.vstack(verts)
        return Body("gripper_path", hulls, allv.min(axis=0), allv.max(axis=0))

    def _swept(self, corners: np.ndarray):
        """A box's corners at both ends of a segment -> its swept volume: exact and without a hull when the
        box only translates (the approach, the lift), else the hull of both boxes."""
        a, b = corners[:8], corners[8:]
        off = b - a
        if np.abs(off - off.mean(axis=0)).max() <= self.p.sweep_tolerance_m:
            return sweep(a, off.mean(axis=0))
        return convex(corners)

    def _score(self, hand: np.ndarray, held: bool, skill: str, control_freq: float) -> list[RiskEdge]:
        path = self._path(hand, skill, control_freq)
        live = path[0] is hand  # the first segment starts where the hand is now: it changes every step
        return self._edges(path, held, live)

    def _edges(self, path: list[np.ndarray], held: bool, live: bool) -> list[RiskEdge]:
        bodies = [self._monitored()] + [self._track(n) for n in self.neighbours]
        # The last segment of a planned pick is the lift, made with the fingers closed on the object.
        closed_from = len(path) - 2 if self.waypoints else len(path)
        sweep = self._sweep(path, closed_from, held, live)
        return risk_edges(bodies, source=self.obj, path=sweep, exclude=self.exclude).edges

    # -- knowledge base ---------------------------------------------------------------------------------
    def _kb_step(self, edges: list[RiskEdge], held: bool, step: int, ask: bool = True
                 ) -> tuple[str, float, float] | None:
        """Write what changed, then ask the rules. Returns (neighbour, risk, threshold) on a replan."""
        added, removed, changed = self.ledger.diff(edges, held, self.poses.time)
        if added or removed:
            self.kb.commit(added, removed, source=f"execution monitor, step {step}")
            self.writes.append(Write(step, len(added), len(removed), tuple(changed)))
        if not ask:
            return None
        pred = "replan_needed" if held else "risk_exceeded"
        rows = self.kb.ask(pred, self.obj, Term("risk", (Var("T"), Var("R"), Var("Th"))), limit=1)
        if not rows:
            return None
        r = rows[0]
        return str(r["T"]).split("#")[-1], float(r["R"]), float(r["Th"])


@dataclass
class MonitorReport:
    """What a monitored run spent and saw (for bench/task_runs.py)."""

    steps: int
    checked: int
    kb_seconds: float
    geometry_seconds: float
    writes: int
    triples_written: int
    triggers: list[Trigger] = field(default_factory=list)

    @classmethod
    def of(cls, monitors: Iterable[ExecutionMonitor]) -> MonitorReport:
        ms = list(monitors)
        return cls(sum(m.steps for m in ms), sum(m.checked for m in ms), sum(m.kb_seconds for m in ms),
                   sum(m.geometry_seconds for m in ms), sum(len(m.writes) for m in ms),
                   sum(w.added + w.removed for m in ms for w in m.writes), [t for m in ms for t in m.triggers])
