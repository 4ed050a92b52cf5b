"""Collision risk in a scene and the replan check (rules/risk.pl), as the execution monitor asks them."""

from __future__ import annotations

from fastapi import APIRouter

from affordkb.api.answers import json_value
from affordkb.api.deps import SceneDep, ServiceDep
from affordkb.api.models import ReplanOut, RiskEdgeOut, RiskOut
from affordkb.api.problems import problem_responses
from affordkb.kb.explain import show

router = APIRouter(prefix="/scenes", tags=["risk"])


@router.get("/{scene}/risk", summary="The current collision-risk edges and the gripped objects",
            responses=problem_responses(404, 503))
def risk(s: ServiceDep, scene: SceneDep) -> RiskOut:
    edges = s.engine.query("collision_risk(S, T, R)", scene=scene, limit=s.limits.query_answers_max)
    held = s.engine.query("gripped(O)", scene=scene, limit=s.limits.query_answers_max)
    return RiskOut(id=scene, edges=[RiskEdgeOut(source=show(r["S"]), target=show(r["T"]), risk=float(r["R"]))
                                    for r in edges.rows],
                   gripped=[show(r["O"]) for r in held.rows])


@router.get("/{scene}/replan", summary="Must the robot replan? (replan_needed/2)",
            description="True when the largest risk on a gripped object exceeds its threshold (its own "
                        "akb:collisionThreshold, else tau_coll); each reason names the target, the risk and the "
                        "threshold.",
            responses=problem_responses(404, 503))
def replan(s: ServiceDep, scene: SceneDep) -> ReplanOut:
    rows = s.engine.query("replan_needed(O, Why)", scene=scene, limit=s.limits.query_answers_max).rows
    reasons = []
    for r in rows:
        why = r["Why"]
        target, value, threshold = why.args if getattr(why, "name", "") == "risk" else (None, None, None)
        reasons.append({"object": show(r["O"]), "target": show(target) if target is not None else None,
                        "risk": value, "threshold": threshold, "reason": json_value(why)})
    return ReplanOut(id=scene, replan=bool(reasons), reasons=reasons)
