"""Category knowledge of kb/objects.ttl read from Python (perception's priors), with subclass inheritance."""

from __future__ import annotations

from functools import lru_cache

from rdflib import RDFS, Graph, URIRef

from affordkb.kb.namespace import AKB


class CategoryKnowledge:
    """What kb/objects.ttl says of a category, inherited along rdfs:subClassOf (a WineBottle is a Bottle)."""

    def __init__(self, kb: Graph) -> None:
        self.kb = kb

    @lru_cache(maxsize=512)  # noqa: B019 - one instance per process; the knowledge does not change
    def lineage(self, cls: URIRef) -> tuple[URIRef, ...]:
        """cls and its superclasses, nearest first."""
        out, frontier = [cls], [cls]
        while frontier:
            nxt = []
            for c in frontier:
                for sup in self.kb.objects(c, RDFS.subClassOf):
                    if isinstance(sup, URIRef) and sup not in out:
                        out.append(sup)
                        nxt.append(sup)
            frontier = nxt
        return tuple(out)

    def is_a(self, cls: URIRef, sup: URIRef) -> bool:
        return sup in self.lineage(cls)

    def _first(self, cls: URIRef, prop: URIRef):
        for c in self.lineage(cls):
            v = self.kb.value(c, prop)
            if v is not None:
                return v
        return None

    def _material(self, cls: URIRef, prop: URIRef) -> float | None:
        material = self._first(cls, AKB.typicalMaterial)
        v = self.kb.value(material, prop) if material is not None else None
        return float(v.toPython()) if v is not None else None

    def density(self, cls: URIRef) -> float | None:
        """kg/m^3 of the category's typical material, or None when the KB does not know it."""
        return self._material(cls, AKB.density)

    def friction(self, cls: URIRef) -> float | None:
        """The friction prior of the category's typical material against the robot's pads, or None when the KB does
        not know it."""
        return self._material(cls, AKB.friction)

    def symmetry(self, cls: URIRef) -> URIRef | None:
        return self._first(cls, AKB.typicalSymmetry)

    def wall_thickness(self, cls: URIRef) -> float | None:
        """The wall thickness (m) of the category's open vessels, or None when it is not one the KB knows as such."""
        w = self._first(cls, AKB.typicalWallThickness)
        return float(w.toPython()) if w is not None else None

    def rests_on(self, part_cls: URIRef | None, lower_cls: URIRef | None) -> bool:
        """Whether a part of class `part_cls` usually rests on one of class `lower_cls` of its object (akb:restsOn:
        a lid on its body)."""
        if part_cls is None or lower_cls is None:
            return False
        return any(self.is_a(lower_cls, b) for c in self.lineage(part_cls) for b in self.kb.objects(c, AKB.restsOn))

    def parts(self, cls: URIRef) -> set[URIRef]:
        return {p for c in self.lineage(cls) for p in self.kb.objects(c, AKB.typicalPart)}

    def object_affordances(self, cls: URIRef) -> set[URIRef]:
        return {a for c in self.lineage(cls) for a in self.kb.objects(c, AKB.objectAffordance)}

    def part_affordances(self, cls: URIRef, part_cls: URIRef) -> set[URIRef]:
        out = set()
        for c in self.lineage(cls):
            for node in self.kb.objects(c, AKB.partAffordance):
                pc = self.kb.value(node, AKB.partClass)
                if pc is not None and self.is_a(part_cls, pc):
                    out |= set(self.kb.objects(node, AKB.affordance))
        return out

    def affords(self, cls: URIRef, affordance: URIRef) -> bool:
        return affordance in self.object_affordances(cls)

    def comment(self, term: URIRef) -> str:
        c = self.kb.value(term, RDFS.comment)
        return str(c) if c is not None else ""

    def label(self, term: URIRef) -> str:
        lab = self.kb.value(term, RDFS.label)
        return str(lab) if lab is not None else str(term).split("#")[-1]
