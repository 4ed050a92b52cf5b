"""The monitored object's risk edges and grip as the scene's graph holds them, and what changed since.

The execution monitor scores eq. 2 every control step; :class:`EdgeLedger` turns the scores into the few
triples that changed (an edge whose risk moved more than the tolerance or crossed the threshold, an edge
that appeared or fell below risk_floor, the grip), in the scene writer's ``risk_<source>_<target>`` nodes.
"""

from __future__ import annotations

from rdflib import RDF, Literal

from affordkb.kb.namespace import AKB
from affordkb.kb.terms import Triple
from affordkb.perception.risk import RiskEdge

GRIPPER = AKB.gripper0  # the agent perception names when it writes akb:holds


class EdgeLedger:
    """The risk edges from ``obj`` and whether it is held, as last written.

    Args:
        obj: The monitored object (the source of the edges).
        threshold: Its collision threshold: an edge crossing it is always rewritten.
        tol: An edge whose risk moved less than this (and did not cross the threshold) is not rewritten.
    """

    def __init__(self, obj: str, threshold: float, tol: float) -> None:
        self.obj = obj
        self.threshold = threshold
        self.tol = tol
        self._edge_triples: dict[str, set] = {}
        self._kb_risk: dict[str, tuple[str, float]] = {}
        self._kb_held = False

    def load(self, cur: set[Triple]) -> None:
        """Take the edges from ``obj`` and its grip from the scene's triples (after someone else wrote)."""
        self._edge_triples = {}
        src = AKB[self.obj]
        nodes = {s for s, p, o in cur if p == AKB.source and o == src}
        for s, p, o in cur:
            if s in nodes:
                self._edge_triples.setdefault(str(s), set()).add((s, p, o))
        self._kb_risk = {}
        for node, ts in self._edge_triples.items():
            target = next(o for _s, p, o in ts if p == AKB.target)
            score = next((o for _s, p, o in ts if p == AKB.riskScore), None)
            self._kb_risk[str(target).split("#")[-1]] = (node, float(score) if score is not None else 0.0)
        self._kb_held = (GRIPPER, AKB.holds, src) in cur

    def diff(self, edges: list[RiskEdge], held: bool, time: float) -> tuple[list, list, list[str]]:
        """(added, removed, neighbours whose edge changed) to bring the graph to ``edges`` at ``time``; the
        ledger then holds them as written."""
        now = Literal(float(time))
        src = AKB[self.obj]
        new = {e.target: round(e.risk, 3) for e in edges}
        added, removed, changed = [], [], []
        for target in sorted(set(new) | set(self._kb_risk)):
            node_name, old = self._kb_risk.get(target, (str(AKB[f"risk_{self.obj}_{target}"]), None))
            node = AKB[node_name.split("#")[-1]]
            r = new.get(target)
            if r is not None and old is not None and not self._moved(old, r):
                continue
            old_triples = self._edge_triples.pop(node_name, set())
            if r is None:  # fell below risk_floor: the edge goes, as perception would drop it
                removed += old_triples
                self._kb_risk.pop(target, None)
            else:
                keep = {(node, RDF.type, AKB.CollisionRisk), (node, AKB.source, src), (node, AKB.target, AKB[target])}
                triples = keep | {(node, AKB.riskScore, Literal(r)), (node, AKB.time, now)}
                removed += old_triples - triples
                added += triples - old_triples
                self._edge_triples[node_name] = triples
                self._kb_risk[target] = (node_name, r)
            changed.append(target)
        if held != self._kb_held:
            grip = [(GRIPPER, RDF.type, AKB.Gripper), (GRIPPER, AKB.holds, src)]
            (added if held else removed).extend(grip)
            self._kb_held = held
        return added, removed, changed

    def _moved(self, old: float, new: float) -> bool:
        """Rewrite an edge when its risk moved more than the tolerance, or crossed the threshold."""
        return abs(new - old) > self.tol or (new > self.threshold) != (old > self.threshold)
