"""The dynamic scene graph: built from a frame, written to the store frame after frame as a diff."""

from __future__ import annotations

import dataclasses
import logging
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from rdflib import RDF, Graph, Literal, URIRef

from affordkb.geometry.bodies import Body, body
from affordkb.geometry.sweeps import swept_volume
from affordkb.kb.knowledge import CategoryKnowledge
from affordkb.kb.namespace import AKB
from affordkb.kb.params import param
from affordkb.kb.terms import Triple
from affordkb.perception.affordances import AffordanceScore, make_affordance_encoder, score_affordances
from affordkb.perception.association import Expected, associate, placed, unclaimed_order
from affordkb.perception.completion import SupportPlane, fit_support
from affordkb.perception.detectors import Detector, make_detector
from affordkb.perception.detectors.base import Detection
from affordkb.perception.frame import FrameError, NotPerceived, RGBDFrame
from affordkb.perception.grounding import Grounder
from affordkb.perception.objects import MIN_POINTS, PerceivedObject, exclusive_parts, perceive
from affordkb.perception.relations import Relation, relations
from affordkb.perception.risk import RiskEdge, risk_edges

log = logging.getLogger(__name__)

# Values that may jitter from frame to frame, and how far they must move to be rewritten.
_NUMERIC = {AKB.position: "position_tolerance", AKB.dimensions: "position_tolerance",
            AKB.centreOfMass: "position_tolerance"}


def vec(v: np.ndarray) -> Literal:
    return Literal(" ".join(f"{x:.4f}" for x in v), datatype=AKB.Vector3)


@dataclass
class SceneGraph:
    """One frame's scene graph: objects and parts, spatial relations, affordances and risk edges."""

    time: float
    objects: list[PerceivedObject]
    relations: list[Relation]
    affordances: list[AffordanceScore]
    risks: list[RiskEdge]
    held: str | None = None
    exact_distance_calls: int = 0
    skipped: list[str] = field(default_factory=list)  # detections that grounded onto no category
    support: SupportPlane | None = None  # the table's plane, None when the frame shows none

    @property
    def written_affordances(self) -> list[AffordanceScore]:
        floor = param("affordance_min")
        return [a for a in self.affordances if a.likelihood >= floor]

    def triplets(self) -> int:
        """Edges of the graph between nodes (the paper's 'triplets'): parts, relations, affordances, risks."""
        return sum(len(o.parts) for o in self.objects) + len(self.relations) + \
            len(self.written_affordances) + len(self.risks)

    def triples(self) -> list[Triple]:
        """The RDF of the graph, SHACL-valid, in the akb: namespace."""
        t = Literal(float(self.time))
        out: list[Triple] = []
        for o in self.objects:
            s = AKB[o.name]
            out += [(s, RDF.type, o.category), (s, AKB.confidence, Literal(round(o.confidence, 3))),
                    (s, AKB.position, vec(o.position)), (s, AKB.dimensions, vec(o.extent)), (s, AKB.time, t)]
            if o.centre_of_mass is not None:
                out.append((s, AKB.centreOfMass, vec(o.centre_of_mass - o.position)))  # object frame: box centre
            if o.mass is not None:
                out.append((s, AKB.mass, Literal(round(o.mass, 4))))
            for p in o.parts:
                out += [(s, AKB.hasPart, AKB[p.name]), (AKB[p.name], RDF.type, p.cls)]
        for a, prop, b in self.relations:
            out.append((AKB[a], prop, AKB[b]))
        robots = {b for _a, prop, b in self.relations if prop == AKB.reachableFrom}
        out += [(AKB[r], RDF.type, AKB.Agent) for r in robots]
        for a in self.written_affordances:
            out.append((AKB[a.subject], AKB.affords, a.affordance))
        for e in self.risks:
            n = AKB[f"risk_{e.source}_{e.target}"]
            out += [(n, RDF.type, AKB.CollisionRisk), (n, AKB.source, AKB[e.source]), (n, AKB.target, AKB[e.target]),
                    (n, AKB.riskScore, Literal(round(e.risk, 3))), (n, AKB.time, t)]
        if self.held is not None:
            out += [(AKB.gripper0, RDF.type, AKB.Gripper), (AKB.gripper0, AKB.holds, AKB[self.held])]
        return out


class SceneGraphBuilder:
    """Frame -> SceneGraph: detect, ground labels onto categories, measure, relate, afford, score risk."""

    def __init__(self, kb: Graph, detector: str | Detector = "sim", encoder: str = "auto",
                 robot_base: np.ndarray | None = None, visual: str = "auto") -> None:
        self.kb = kb
        self.know = CategoryKnowledge(kb)
        self.detector = make_detector(detector) if isinstance(detector, str) else detector
        self.grounder = Grounder(kb, encoder)
        self.phi = make_affordance_encoder(self.grounder.encoder, self.know, visual)
        # What an open-vocabulary detector looks for: the label of every category the ontology knows.
        self.prompts = sorted({forms[0] for forms in self.grounder.vocab["category"].values()})
        self.robot_base = robot_base
        self._category_cache: dict[str, URIRef | None] = {}

    def category(self, label: str) -> URIRef | None:
        if label not in self._category_cache:
            m = self.grounder.best(label, "category")
            self._category_cache[label] = m.term if m else None
        return self._category_cache[label]

    def build(self, frame: RGBDFrame, target: str | None = None, held: str | None = None,
              path: list[np.ndarray] | None = None, detector: Detector | None = None,
              expect: Sequence[Expected] = ()) -> SceneGraph:
        """The scene graph of one frame.

        Args:
            target: the object about to be grasped (risk edges go from it), or None for all pairs.
            held: the object the gripper holds now (risk edges go from it; written as akb:holds).
            path: the gripper's planned poses (approach and lift), for the trajectory term of eq. 2.
            detector: detect with this one instead of the builder's (a run's own seeded, noisy detector).
            expect: the named objects the robot expects to see (perception.association): a detection that does
                not name its object is the expected one it matches, else a new one, named by its category and
                numbered by position on the table.

        Raises:
            FrameError: the frame is malformed or a detection has an empty mask or no depth; NotPerceived (a
                FrameError) when ``held`` or ``target`` is not among the objects perceived.
        """
        frame.validate()
        detections = exclusive_masks((detector or self.detector).detect(frame, self.prompts), frame.shape)
        support = self.support(frame, detections)
        objects, skipped, grounded = [], [], []
        for det in detections:
            cat = self.category(det.label)
            if cat is None:
                skipped.append(det.label)
                log.info("no category for detection %r; left out of the graph", det.label)
            else:
                grounded.append((det, cat))
        for (det, cat), name in zip(grounded, self.names(frame, grounded, expect)):
            part_classes = {}
            for part in det.parts:
                m = self.grounder.best(part.replace("_", " "), "part")
                if m is not None:
                    part_classes[part] = m.term
            objects.append(perceive(frame, det, name, cat, self.know, part_classes, support))
        names = {o.name for o in objects}
        source = held or target
        if source is not None and source not in names:
            raise NotPerceived(source, names)
        bodies = [self.body(o) for o in objects]
        sweep = swept_volume(path) if path is not None else None
        rels = relations(objects, self.know, self.robot_base)
        supports = frozenset(b for a, p, b in rels if a == source and p in (AKB.on, AKB["in"], AKB.inside))
        stats = risk_edges(bodies, source=source, path=sweep, exclude=supports)
        affs = score_affordances(objects, self.phi, self.know, frame)
        return SceneGraph(frame.time, objects, rels, affs, stats.edges, held, stats.exact_calls, skipped, support)

    @staticmethod
    def names(frame: RGBDFrame, grounded: list[tuple[Detection, URIRef]], expect: Sequence[Expected]) -> list[str]:
        """A name for each grounded detection: its own when the source names it (the simulator's oracle, a
        client's segmentation), else the expected object it is (:func:`associate`), else ``<category><k>``."""
        names: list[str | None] = [det.name or None for det, _ in grounded]
        anonymous = [i for i, n in enumerate(names) if n is None]
        if not anonymous:
            return names  # type: ignore[return-value]
        where = {i: placed(frame, grounded[i][0].mask) for i in anonymous}
        at = {i: w[0] for i, w in where.items()}
        open_ = [e for e in expect if e.name not in names]
        matched = associate([grounded[i][1] for i in anonymous], [at[i] for i in anonymous], open_,
                            sizes=[where[i][1] for i in anonymous])
        for k, name in matched.items():
            names[anonymous[k]] = name
        used = {n for n in names if n} | {e.name for e in expect}
        counts: Counter[str] = Counter()
        for i in unclaimed_order(at, [i for i in anonymous if names[i] is None]):
            stem = str(grounded[i][1]).split("#")[-1].lower()
            while f"{stem}{counts[stem]}" in used:
                counts[stem] += 1
            names[i] = f"{stem}{counts[stem]}"
            used.add(names[i])
        return names  # type: ignore[return-value]

    @staticmethod
    def support(frame: RGBDFrame, detections: list[Detection]) -> SupportPlane | None:
        """The table's plane among the pixels no detection claims, or None when the frame shows no table (then
        the objects keep the box model of their centre of mass: perception.objects.mass_model)."""
        claimed = np.zeros(frame.shape, dtype=bool)
        for det in detections:
            if det.mask.shape == frame.shape:  # a malformed mask is perceive's to report, by name
                claimed |= det.mask
        try:
            return fit_support(frame, claimed)
        except FrameError as e:
            log.info("no support plane in frame at t=%g: %s", frame.time, e)
            return None

    @staticmethod
    def body(o: PerceivedObject) -> Body:
        """Convex pieces: one hull per perceived part (a mug's handle and body), else one for the object."""
        pieces = [p.points for p in o.parts if len(p.points) >= 4] or [o.points]
        return body(o.name, pieces)


class SceneWriter:
    """Writes scene graphs of one scene frame after frame, sending only what changed.

    Positions and sizes that moved less than position_tolerance keep their old value, and a node's time
    changes only when something else about it changed, so a still scene writes nothing.
    """

    def __init__(self, store, scene: str) -> None:
        self.store = store
        self.scene = scene
        self.current: set[Triple] = set()

    def write(self, graph: SceneGraph) -> tuple[int, int]:
        """Commit the graph as a diff; return (added, removed). Nothing is written if validation fails."""
        # The store is the truth: the execution monitor writes risk edges into this scene between frames.
        self.current = self.store.triples(self.scene) if self.store.has_scene(self.scene) else set()
        new = self._stabilise(graph.triples())
        added = new - self.current
        removed = self.current - new
        if added or removed:
            with self.store.transaction(self.scene, source=f"scene graph at t={graph.time:g}") as tx:
                tx.remove_all(removed)
                tx.add_all(sorted(added))
        self.current = new
        return len(added), len(removed)

    def commit(self, added: list[Triple], removed: list[Triple], source: str) -> None:
        """Write a change made between frames (the execution monitor's risk edges and grip) as one validated
        transaction, and keep :attr:`current` what the store holds."""
        with self.store.transaction(self.scene, source=source) as tx:
            tx.remove_all(removed)
            tx.add_all(added)
        self.current.difference_update(removed)
        self.current.update(added)

    def _stabilise(self, triples: list[Triple]) -> set[Triple]:
        old: dict[tuple, Literal] = {(s, p): o for s, p, o in self.current if p in _NUMERIC or p == AKB.time}
        out: set[Triple] = set()
        for s, p, o in triples:
            if p in _NUMERIC and (s, p) in old and _close(old[(s, p)], o, param(_NUMERIC[p])):
                o = old[(s, p)]
            out.add((s, p, o))
        # Keep a node's old time when nothing else about it changed.
        changed = {s for s, p, o in out - self.current if p != AKB.time} | \
                  {s for s, p, o in self.current - out if p != AKB.time}
        final = set()
        for s, p, o in out:
            if p == AKB.time and s not in changed and (s, p) in old:
                o = old[(s, p)]
            final.add((s, p, o))
        return final


def _close(a: Literal, b: Literal, tol: float) -> bool:
    try:
        va = np.array([float(x) for x in str(a).split()])
        vb = np.array([float(x) for x in str(b).split()])
    except ValueError:
        return False
    return va.shape == vb.shape and float(np.max(np.abs(va - vb))) <= tol


def exclusive_masks(detections: list[Detection], shape: tuple[int, int]) -> list[Detection]:
    """The detections with masks that share no pixel (see :func:`~affordkb.perception.objects.exclusive_parts`);
    masks of the frame's ``shape`` only (a malformed one is perceive's to report, by name)."""
    shaped = [i for i, d in enumerate(detections) if d.mask.ndim == 2 and d.mask.shape == tuple(shape)]
    if len(shaped) < 2:
        return detections
    masks = exclusive_parts({str(i): detections[i].mask for i in shaped})
    out = list(detections)
    for i in shaped:
        if masks[str(i)].sum() != detections[i].mask.sum():
            out[i] = dataclasses.replace(detections[i], mask=masks[str(i)], box=None)
    # A detection left with almost nothing (a box around another object's, as an open-vocabulary detector gives)
    # was the other object: it goes, where an empty mask from the detector itself stays an error.
    return [d for i, d in enumerate(out) if out[i] is detections[i] or d.mask.sum() >= MIN_POINTS]
