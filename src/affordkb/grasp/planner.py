"""The grasp planner: sample, score, check collisions, then let Prolog choose among the candidates.

Every method runs this same code; they differ only in the criteria rules/choice.pl gives them
(method/2): `geometry` ranks by s_geom and trusts a static check of the hand at the grasp, `collision`
also checks the approach and lift, `com` ranks by s_stable (eq. 3), and `full` adds the knowledge base's
grasp_part/3, forbidden_part/3 and the handle rule to s_stable and the path check.
"""

from __future__ import annotations

import itertools
import json
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from affordkb import paths
from affordkb.geometry.object_geometry import ObjectGeometry
from affordkb.grasp.candidate import GraspCandidate
from affordkb.grasp.collision import CollisionChecker
from affordkb.grasp.plan import GraspPlan
from affordkb.grasp.sampler import sample_antipodal
from affordkb.grasp.scores import stability
from affordkb.kb.engine import PrologEngine
from affordkb.kb.explain import render_proof, show
from affordkb.kb.goals import Var, conj, goal
from affordkb.kb.namespace import AKB
from affordkb.kb.params import param
from affordkb.kb.terms import Term

# The planning methods (rules/choice.pl's method/2): those of kb/methods.json that have criteria of their own.
METHODS = tuple(m["name"] for m in json.loads((paths.root() / "kb" / "methods.json").read_text())["methods"]
                if "criteria" in m)
_plan_ids = itertools.count(1)
# A caller's check beyond the planner's own: a candidate -> the names it must not be taken for (none: fine).
Veto = Callable[[GraspCandidate], list[str]]


@dataclass
class PlanSettings:
    """How much work one plan does; the defaults are what the tests and benchmarks use."""

    candidates: int = 300
    approaches: int = 6
    seed: int = 0
    approach_distance: float = 0.10   # m of straight approach checked before the grasp
    lift_height: float = 0.30         # m of straight lift checked after it (DESIGN: lift at least 30 cm)
    # Collision checks cost about 1 ms each, so they go in score order: per part and per score the methods
    # rank by (s_geom, s_stable), check the best until `free_per_part` pass or `max_checks_per_part` were
    # checked. Unchecked candidates are not offered to the rules: each ranks below a checked free one. When the
    # rules accept none of those checked, the next as many are checked, and so on until one is accepted or
    # every candidate was checked (GraspPlanner.plan).
    free_per_part: int = 3
    max_checks_per_part: int = 400
    # Surface points drawn on each part at the least (sampler.py): a perceived part seen from one side (a mug's
    # handle, 2 % of the surface) gets a handful by area alone. 0: by area only, as on the simulator's models.
    min_part_samples: int = 0

    def __post_init__(self) -> None:
        # Zero would check nothing, round after round (GraspPlanner.plan checks further while none is accepted).
        for name in ("candidates", "approaches", "free_per_part", "max_checks_per_part"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"PlanSettings.{name} must be at least 1, got {getattr(self, name)!r}")


def by_id_part(candidates: list[GraspCandidate], cid: int) -> str:
    return next(c.part for c in candidates if c.id == cid)


class GraspPlanner:
    def __init__(self, engine: PrologEngine, settings: PlanSettings | None = None) -> None:
        self.engine = engine
        self.settings = settings or PlanSettings()

    def part_iri(self, obj: str, part: str) -> str:
        return str(AKB[obj] if part == obj else AKB[f"{obj}_{part}"])

    def plan(self, scene: str, task: str, target: ObjectGeometry, obstacles: CollisionChecker,
             method: str = "full", candidates: list[GraspCandidate] | None = None,
             explain: bool = True, veto: Veto | None = None) -> GraspPlan:
        """Plan a grasp of `target` for `task` in `scene` (whose graph holds the object and its parts).

        Args:
            obstacles: the collision checker holding every other object and the table.
            candidates: reuse candidates already sampled and checked (the task runs compare methods on
                the same ones); None samples and checks anew.
            explain: also return the proof of the choice (explain/2) and of the part's role.
            veto: after a replan trigger, the execution monitor's verdict on a candidate (the neighbours it
                would stop the pick for). A vetoed candidate is not offered to the rules, whatever the
                method, and its reason is `flagged(Names)`; sampling checks further candidates instead.
        """
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; methods: {', '.join(METHODS)}")
        if not self.engine.query(goal("task", task), scene=scene, limit=1):
            known = sorted(show(r["T"]) for r in self.engine.query("task(T)", scene=scene))
            raise ValueError(f"unknown task {task!r}; tasks: {', '.join(known)} (or their labels: pouring, ...)")
        t: dict[str, float] = {}
        t0 = time.perf_counter()
        flagged: dict[int, list[str]] = {}
        judge = None if veto is None else _recording(veto, flagged)
        shared = candidates is not None
        if candidates is None:
            candidates = self.candidates(target, obstacles, judge)
        elif judge is not None:
            for c in candidates:  # shared with other plans: judged here, left unchanged
                if c.static_free:
                    judge(c)
        t["sample_score_check"] = (time.perf_counter() - t0) * 1e3
        t1 = time.perf_counter()
        # A task IRI, label or local name, a method such as full-no-com: all atoms (goal() quotes them).
        obj = target.name
        grasp_parts = [show(r["P"]) for r in self.engine.query(goal("grasp_part", task, obj, Var("P")), scene=scene)]
        forbidden = [show(r["P"]) for r in self.engine.query(goal("forbidden_part", task, obj, Var("P")), scene=scene)]
        plan_id = f"plan{next(_plan_ids)}"
        rounds, extra = 1, 0.0
        try:
            while True:
                offered = [c for c in candidates if c.id not in flagged]
                self.engine.call_json("py_add_plan", plan_id, json.dumps(self.facts(target, offered)))
                ids = self.engine.query(goal("ranked", plan_id, method, task, Var("Ids")), scene=scene).rows[0]["Ids"]
                # None accepted of those checked: check the next ones in score order (never a shared list's).
                if ids or shared:
                    break
                if all(c.static_free is not None for c in candidates):
                    break  # every candidate was checked: none is acceptable
                t2 = time.perf_counter()
                # Twice as many each round: a plan that accepts nothing is ranked a few times, not once per few.
                rounds *= 2
                while not self.check(candidates, target, obstacles, judge, rounds):
                    rounds *= 2  # the next ones in both score orders were checked already: look further
                extra += time.perf_counter() - t2
                self.engine.call_json("py_drop_plan", plan_id)
            anon = Var("_")
            rejected = Term("rejected", (plan_id, method, task, Var("Id"), Var("Why")))
            why = self.engine.query(conj(goal("candidate", plan_id, Var("Id"), anon, anon, anon, anon),
                                         goal("once", rejected)), scene=scene, limit=10_000).rows
            explanation = ""
            if ids and explain:
                chosen = Term("chosen_grasp", (plan_id, method, task, Var("_")))
                proof = self.engine.query(goal("explain", chosen, Var("P")), scene=scene, limit=1).rows
                explanation = render_proof(proof[0]["P"]) if proof else ""
                part = self.part_iri(target.name, by_id_part(candidates, ids[0]))
                why_part = self.engine.query(goal("explain", Term("grasp_part", (task, obj, part)), Var("P")),
                                             scene=scene, limit=1).rows
                if why_part:
                    explanation += "\nand the part is the one the task needs, because\n" + \
                        render_proof(why_part[0]["P"], indent=1)
        finally:
            self.engine.call_json("py_drop_plan", plan_id)
        t["sample_score_check"] += extra * 1e3
        t["reason"] = (time.perf_counter() - t1 - extra) * 1e3
        by_id = {c.id: c for c in candidates}
        reasons = {r["Id"]: show(r["Why"]) for r in why}
        reasons.update({c.id: "unchecked" for c in candidates if c.static_free is None})
        reasons.update({cid: f"flagged({', '.join(names)})" for cid, names in flagged.items()})
        counts: dict[str, int] = {}
        for r in reasons.values():
            key = r if r.startswith("collides") else r.split("(")[0]  # collides(path), forbidden_part, flagged
            counts[key] = counts.get(key, 0) + 1
        ranked = [by_id[i] for i in ids]
        return GraspPlan(scene=scene, task=task, object=target.name, method=method, ranked=ranked,
                         candidates=len(candidates), rejected=counts, grasp_parts=grasp_parts,
                         forbidden_parts=forbidden, explanation=explanation, timings=t, reasons=reasons)

    def candidates(self, target: ObjectGeometry, obstacles: CollisionChecker,
                   veto: Veto | None = None) -> list[GraspCandidate]:
        """Sample, score (eq. 3) and collision-check candidates over all of the target's parts.

        A candidate the `veto` names anything for counts as colliding with those names (it is not one of
        the `free_per_part`), so that the search goes on past it."""
        s = self.settings
        cands = sample_antipodal(target, n=s.candidates, seed=s.seed, approaches=s.approaches,
                                 min_part_samples=s.min_part_samples)
        stability(cands, target.com, param("lambda_com"))
        self.check(cands, target, obstacles, veto)
        return cands

    def check(self, cands: list[GraspCandidate], target: ObjectGeometry, obstacles: CollisionChecker,
              veto: Veto | None = None, rounds: int = 1) -> int:
        """Collision-check candidates in score order, per part and per score: the best until ``rounds`` times
        free_per_part are free or ``rounds`` times max_checks_per_part were looked at (those checked before
        count, and are not checked again). Returns how many it checked now."""
        s = self.settings
        checked = 0
        for part in sorted({c.part for c in cands}):
            mine = [c for c in cands if c.part == part]
            for key in (lambda c: c.s_geom, lambda c: c.s_stable or 0.0):
                free = 0
                for n, c in enumerate(sorted(mine, key=key, reverse=True)):
                    if free >= rounds * s.free_per_part or n >= rounds * s.max_checks_per_part:
                        break
                    if c.static_free is None:
                        checked += 1
                        hits = obstacles.hits(c, target, approach_distance=s.approach_distance,
                                              lift_height=s.lift_height, steps=1)
                        c.static_free = not hits["grasp"]
                        c.collides_with = sorted({x for names in hits.values() for x in names})
                        c.collision_free = not c.collides_with
                        flagged = veto(c) if veto is not None and c.static_free else []
                        if flagged:
                            c.collides_with = sorted(set(c.collides_with) | set(flagged))
                            c.collision_free = False
                    free += bool(c.collision_free)
        return checked

    def facts(self, target: ObjectGeometry, candidates: list[GraspCandidate]) -> dict:
        """The plan's facts for rules/choice.pl: candidates, approach directions, handles' outward axes."""
        rows = []
        for c in candidates:
            if c.static_free is None:
                continue  # never checked: cannot pass any method's collision criterion
            rows.append({"id": c.id, "object": str(AKB[target.name]), "part": self.part_iri(target.name, c.part),
                         "s_geom": float(c.s_geom), "s_stable": float(c.s_stable or 0.0),
                         "static_free": c.static_free is True, "path_free": c.collision_free is True,
                         "approach": [float(x) for x in c.approach]})
        return {"candidates": rows, "part_outward": self.outward(target)}

    def outward(self, target: ObjectGeometry) -> list[dict]:
        """For each part, the horizontal direction from the rest of the object to it (a handle's outward axis)."""
        out = []
        centres = {p: np.asarray(m.vertices).mean(axis=0) for p, m in target.parts.items()}
        if len(centres) < 2:
            return out
        for p, c in centres.items():
            rest = np.mean([v for q, v in centres.items() if q != p], axis=0)
            d = c - rest
            d[2] = 0.0
            n = float(np.linalg.norm(d))
            if n > 1e-6:
                out.append({"part": self.part_iri(target.name, p), "vector": [float(x) for x in d / n]})
        return out


def _recording(veto: Veto, flagged: dict[int, list[str]]) -> Veto:
    """The veto, noting each candidate it names anything for in `flagged` (id -> names)."""
    def judge(c: GraspCandidate) -> list[str]:
        names = list(veto(c))
        if names:
            flagged[c.id] = names
        return names
    return judge
