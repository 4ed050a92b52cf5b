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
from affordkb.grasp.sampler import sample_antipodal, seat
from affordkb.grasp.scores import stability
from affordkb.kb.engine import PrologEngine
from affordkb.kb.explain import render_proof, show
from affordkb.kb.goals import Var, goal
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
    # Collision checks are the expensive step, so a plan checks the candidates the rules would take in the
    # order they would rank them (choice.pl's prospects/4), `first_checks` at first and twice as many each round
    # after, until `accepted` are acceptable or none is left: those are then the best acceptable of all.
    # Five: the executive tries up to five grasps (Executive.execute's attempts).
    accepted: int = 5
    first_checks: int = 8
    # Surface points drawn on each part at the least (sampler.py): a perceived part seen from one side (a mug's
    # handle, 2 % of the surface) gets a handful by area alone. 0: by area only, as on the simulator's models.
    min_part_samples: int = 0

    def __post_init__(self) -> None:
        # Zero would check nothing, round after round, or want no grasp at all.
        for name in ("candidates", "approaches", "accepted", "first_checks"):
            if int(getattr(self, name)) < 1:
                raise ValueError(f"PlanSettings.{name} must be at least 1, got {getattr(self, name)!r}")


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
            candidates: reuse candidates already sampled (the task runs compare methods on the same ones);
                None samples anew. Those not checked yet are checked as this plan needs them (a check's
                answer is the candidate's and the scene's, whichever plan asks).
            explain: also return the proof of the choice (explain/2) and of the part's role.
            veto: after a replan trigger, the execution monitor's verdict on a candidate (the neighbours it
                would stop the pick for). A vetoed candidate is not offered to the rules, whatever the
                method, and its reason is `flagged(Names)`; the plan checks further candidates instead.
        """
        if method not in METHODS:
            raise ValueError(f"unknown method {method!r}; methods: {', '.join(METHODS)}")
        if not self.engine.query(goal("task", task), scene=scene, limit=1):
            known = sorted(show(r["T"]) for r in self.engine.query("task(T)", scene=scene))
            raise ValueError(f"unknown task {task!r}; tasks: {', '.join(known)} (or their labels: pouring, ...)")
        t = {"sample": 0.0, "check": 0.0, "reason": 0.0}
        t0 = time.perf_counter()
        if candidates is None:
            candidates = self.sample(target)
        t["sample"] = (time.perf_counter() - t0) * 1e3
        t1 = time.perf_counter()
        # A task IRI, label or local name, a method such as full-no-com: all atoms (goal() quotes them).
        obj = target.name
        grasp_parts = [show(r["P"]) for r in self.engine.query(goal("grasp_part", task, obj, Var("P")), scene=scene)]
        forbidden = [show(r["P"]) for r in self.engine.query(goal("forbidden_part", task, obj, Var("P")), scene=scene)]
        plan_id = f"plan{next(_plan_ids)}"
        by_id = {c.id: c for c in candidates}
        flagged: dict[int, list[str]] = {}
        checking = 0.0
        try:
            # Parts the method turns down whole (a mug's body, for pouring) are told once, not candidate by candidate.
            whole = self._parts_rejected(plan_id, method, task, target, candidates, scene)
            offered = [c for c in candidates if c.part not in whole]
            self._bridge("py_add_plan", plan_id, self.facts_text(target, offered))
            if veto is not None:  # candidates checked before this plan: the veto is this plan's
                self._tell(plan_id, [], self._judge([c for c in offered if c.static_free], veto, flagged))
            prospects = self._ids("prospects", plan_id, method, task, scene)
            ids = self._ids("ranked", plan_id, method, task, scene)
            size = self.settings.first_checks
            while todo := self._to_check(prospects, ids, by_id):
                batch = todo[:size]
                size *= 2  # a plan that accepts few of those it checks is ranked a few times, not once per few
                t2 = time.perf_counter()
                self.check(batch, target, obstacles)
                checking += time.perf_counter() - t2
                vetoed = self._judge([c for c in batch if c.static_free], veto, flagged) if veto is not None else []
                self._tell(plan_id, batch, vetoed)
                ids = self._ids("ranked", plan_id, method, task, scene)
            reasons = {c.id: whole[c.part] for c in candidates if c.part in whole}
            reasons.update({cid: why for why, cids in self._bridge("py_plan_reasons", plan_id, method, task)["reasons"]
                            for cid in cids})
            explanation = ""
            if ids and explain:
                chosen = Term("chosen_grasp", (plan_id, method, task, Var("_")))
                proof = self.engine.query(goal("explain", chosen, Var("P")), scene=scene, limit=1).rows
                explanation = render_proof(proof[0]["P"]) if proof else ""
                part = self.part_iri(target.name, by_id[ids[0]].part)
                why_part = self.engine.query(goal("explain", Term("grasp_part", (task, obj, part)), Var("P")),
                                             scene=scene, limit=1).rows
                if why_part:
                    explanation += "\nand the part is the one the task needs, because\n" + \
                        render_proof(why_part[0]["P"], indent=1)
        finally:
            self._bridge("py_drop_plan", plan_id)
        t["check"] = checking * 1e3
        t["reason"] = (time.perf_counter() - t1 - checking) * 1e3
        t["sample_score_check"] = t["sample"] + t["check"]
        reasons.update({cid: f"flagged({', '.join(names)})" for cid, names in flagged.items()})
        counts: dict[str, int] = {}
        for r in reasons.values():
            key = r if r.startswith("collides") else r.split("(")[0]  # collides(path), forbidden_part, flagged
            counts[key] = counts.get(key, 0) + 1
        unchecked = counts.pop("unchecked", 0)  # not turned down: never needed (GraspPlan.unchecked)
        ranked = [by_id[i] for i in ids]
        return GraspPlan(scene=scene, task=task, object=target.name, method=method, ranked=ranked,
                         candidates=len(candidates), rejected=counts, unchecked=unchecked, grasp_parts=grasp_parts,
                         forbidden_parts=forbidden, explanation=explanation, timings=t, reasons=reasons)

    def _bridge(self, name: str, *args: str) -> dict:
        """A bridge.pl call of the plan's; its error (a bug of ours, never the user's input) is raised."""
        out = self.engine.call_json(name, *args)
        if not out.get("ok"):
            raise RuntimeError(f"{name}: {out.get('error', {}).get('message', out)}")
        return out

    def _parts_rejected(self, plan_id: str, method: str, task: str, target: ObjectGeometry,
                        candidates: list[GraspCandidate], scene: str) -> dict[str, str]:
        """choice.pl's part_rejected/6: part -> why the method turns down every grasp of it (the others absent)."""
        out = {}
        for part in sorted({c.part for c in candidates}):
            rows = self.engine.query(goal("part_rejected", plan_id, method, task, str(AKB[target.name]),
                                          self.part_iri(target.name, part), Var("Why")), scene=scene, limit=1).rows
            if rows:
                out[part] = show(rows[0]["Why"])
        return out

    def _to_check(self, prospects: list[int], ids: list[int], by_id: dict[int, GraspCandidate]) -> list[GraspCandidate]:
        """The unchecked prospects that could still rank among the first `accepted`: all of them while fewer are
        acceptable, else those ranked above the last of those (ranked/4 orders as prospects/4 does, so the acceptable
        are a subsequence of the prospects). None left: the first `accepted` are those of checking every candidate,
        whichever checks other plans did on shared candidates before."""
        k = self.settings.accepted
        ahead = prospects if len(ids) < k else prospects[:prospects.index(ids[k - 1])]
        return [by_id[i] for i in ahead if by_id[i].static_free is None]

    def _ids(self, name: str, plan_id: str, method: str, task: str, scene: str) -> list[int]:
        """choice.pl's prospects/4 or ranked/4: candidate ids, best first."""
        return self.engine.query(goal(name, plan_id, method, task, Var("Ids")), scene=scene).rows[0]["Ids"]

    def _tell(self, plan_id: str, checked: list[GraspCandidate], withdrawn: list[int]) -> None:
        """What the checks found (choice.pl's set_free/4), and the candidates no longer offered (withdraw/2)."""
        updates = [f"f({c.id},{_bool(c.static_free)},{_bool(c.collision_free)})" for c in checked]
        updates += [f"w({i})" for i in withdrawn]
        if updates:
            self._bridge("py_check_plan", plan_id, "[" + ",".join(updates) + "]")

    @staticmethod
    def _judge(cands: list[GraspCandidate], veto: Veto, flagged: dict[int, list[str]]) -> list[int]:
        """The veto on candidates clear at the grasp; the ids it names anything for (noted in `flagged`)."""
        out = []
        for c in cands:
            if c.id not in flagged:
                names = list(veto(c))
                if names:
                    flagged[c.id] = names
                    out.append(c.id)
        return out

    def sample(self, target: ObjectGeometry) -> list[GraspCandidate]:
        """Candidates over all of the target's parts, scored by eq. 3; not seated, not checked (plan does both
        for those it needs)."""
        s = self.settings
        cands = sample_antipodal(target, n=s.candidates, seed=s.seed, approaches=s.approaches,
                                 min_part_samples=s.min_part_samples, seated=False)
        stability(cands, target.com, param("lambda_com"))
        return cands

    def candidates(self, target: ObjectGeometry, obstacles: CollisionChecker) -> list[GraspCandidate]:
        """Sample, score (eq. 3) and collision-check every candidate over all of the target's parts: plans
        given these rank every acceptable candidate, not only the best few."""
        cands = self.sample(target)
        self.check(cands, target, obstacles)
        return cands

    def check(self, cands: list[GraspCandidate], target: ObjectGeometry, obstacles: CollisionChecker) -> int:
        """Seat and collision-check the candidates not checked yet (at the grasp, along the approach and the lift);
        returns how many it checked."""
        s = self.settings
        todo = [c for c in cands if c.static_free is None]
        seat(target, todo)
        for c, hits in zip(todo, obstacles.hits_many(todo, target, s.approach_distance, s.lift_height)):
            c.static_free = not hits["grasp"]
            c.collides_with = sorted({x for names in hits.values() for x in names})
            c.collision_free = not c.collides_with
        return len(todo)

    def facts_text(self, target: ObjectGeometry, candidates: list[GraspCandidate]) -> str:
        """The plan's facts for rules/choice.pl as bridge.pl's py_add_plan/3 reads them: every candidate with its
        scores, collision status (unchecked until checked) and approach, and the handles' outward axes."""
        parts = sorted({c.part for c in candidates} | set(target.parts))
        index = {p: k for k, p in enumerate(parts)}
        rows = [_CANDIDATE % (c.id, index[c.part], float(c.s_geom), float(c.s_stable or 0.0), _bool(c.static_free),
                              _bool(c.collision_free), *c.pose[:3, 2].tolist()) for c in candidates]
        out = [f"o({index[o['part']]},{','.join(repr(float(x)) for x in o['vector'])})"
               for o in self.outward(target)]
        names = ",".join(_atom(self.part_iri(target.name, p)) for p in parts)
        return f"plan({_atom(str(AKB[target.name]))},[{names}],[{','.join(rows)}],[{','.join(out)}])"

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
                out.append({"part": p, "vector": [float(x) for x in d / n]})
        return out


# One candidate of py_add_plan/3's text. Nine digits of a score keep its rank (the six candidates of one contact
# pair tie exactly, as they should); six of an approach are a micro-radian. Fewer digits are less text to read.
_CANDIDATE = "c(%d,%d,%.9g,%.9g,%s,%s,%.6g,%.6g,%.6g)"


def _bool(v: bool | None) -> str:
    """A collision status as choice.pl's free/2 holds it."""
    return "unchecked" if v is None else ("true" if v else "false")


def _atom(text: str) -> str:
    """Text as a quoted Prolog atom."""
    return "'" + text.replace("\\", "\\\\").replace("'", "\\'") + "'"
