"""Checks every write against ontology/shapes.ttl and the vocabulary before it commits.

The shapes use a small part of SHACL Core (targets by class, subjects-of and objects-of; sh:class,
sh:datatype, sh:nodeKind, sh:in, counts and numeric ranges on simple paths). They are compiled once
into Python checks, and a change is checked only at the nodes it touches and the nodes that point at
them, so a control step's ten-triple update costs microseconds, not a whole-graph SHACL run. Shapes
that use any other SHACL term are refused when loaded, so no constraint is ever silently ignored.
sh:datatype also checks the lexical forms of our datatypes: akb:Vector3 and akb:Pose (3 and 7 numbers), and
akb:Covariance6 (36 finite numbers, symmetric, with a non-negative diagonal), saying which entry is wrong.
tests/kb/test_validation.py checks that pyshacl, the reference implementation, agrees.
"""

from __future__ import annotations

import difflib
import math
import re
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field

from rdflib import RDF, RDFS, BNode, Graph, Literal, Namespace, URIRef
from rdflib.namespace import OWL, XSD
from rdflib.term import Node

from affordkb.kb.errors import Violation
from affordkb.kb.namespace import AKB, shorten
from affordkb.kb.terms import Triple

SH = Namespace("http://www.w3.org/ns/shacl#")

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_NUMBER_RE = re.compile(_NUMBER)  # one number, with fullmatch
_LEXICAL = {
    AKB.Vector3: re.compile(rf"^{_NUMBER} {_NUMBER} {_NUMBER}$"),
    AKB.Pose: re.compile(rf"^{_NUMBER}(?: {_NUMBER}){{6}}$"),
}
# akb:Covariance6: 36 numbers, a 6x6 row-major in the order below; symmetric within this share of its largest
# magnitude (what PoseTracker accepts), with a non-negative diagonal (variances).
_COVARIANCE_AXES = ("rx", "ry", "rz", "tx", "ty", "tz")
_COVARIANCE_SYMMETRY = 1e-9
_BAD_IRI = re.compile(r'[\x00-\x20<>"{}|^`\\]')
# Numbers the rules compute with: an infinite or NaN value (written "INF", "NaN", or too large, "1e400") makes
# Prolog's arithmetic raise in every rule that reads it (collision_risk/3, replan_needed/2 ...), not just once.
_FLOATING = frozenset({XSD.double, XSD.float, XSD.decimal})
_RANGE_OPS = {SH.minInclusive: ">=", SH.maxInclusive: "<=", SH.minExclusive: ">", SH.maxExclusive: "<"}
# Terms of the hot paths, made once: each namespace attribute access builds a new URIRef (about 2 us).
_TYPE = RDF.type
_STRING = XSD.string
_COVARIANCE6 = AKB.Covariance6
_MIN_INCL, _MAX_INCL, _MIN_EXCL = SH.minInclusive, SH.maxInclusive, SH.minExclusive
_KINDS = {SH.IRI: (URIRef,), SH.BlankNode: (BNode,), SH.Literal: (Literal,),
          SH.BlankNodeOrIRI: (BNode, URIRef), SH.IRIOrLiteral: (URIRef, Literal),
          SH.BlankNodeOrLiteral: (BNode, Literal)}
_SUPPORTED = {
    RDF.type, RDFS.comment, RDFS.label, SH.targetClass, SH.targetSubjectsOf, SH.targetObjectsOf,
    SH.property, SH.path, SH.minCount, SH.maxCount, SH.datatype, SH["class"], SH.nodeKind, SH["in"],
    SH.minInclusive, SH.maxInclusive, SH.minExclusive, SH.maxExclusive, SH.message, SH.severity, SH.name,
}


@dataclass
class PropertyRule:
    path: URIRef
    min_count: int | None = None
    max_count: int | None = None
    datatype: URIRef | None = None
    cls: URIRef | None = None
    node_kind: URIRef | None = None
    allowed: frozenset[Node] | None = None
    ranges: list[tuple[URIRef, float]] = field(default_factory=list)  # (sh:minInclusive, 0.0) ...
    message: str | None = None


@dataclass
class NodeRule:
    name: str
    target_classes: list[URIRef] = field(default_factory=list)
    subjects_of: list[URIRef] = field(default_factory=list)
    objects_of: list[URIRef] = field(default_factory=list)
    cls: URIRef | None = None
    properties: list[PropertyRule] = field(default_factory=list)
    message: str | None = None

    @property
    def predicates(self) -> set[Node]:
        """The predicates whose change can change this rule's verdict on a node (rdf:type always can)."""
        return {RDF.type, *self.subjects_of, *self.objects_of, *(p.path for p in self.properties)}


class DataView:
    """The scene as it would be after a change (base + added - removed), together with the knowledge
    graphs. Validation reads only through these few lookups."""

    def __init__(self, base: Graph | None, kb: Graph, added: Iterable[Triple] = (), removed: Iterable[Triple] = (),
                 known: DataView | None = None):
        """known: a view of the same base without the change, whose lookups this one reuses."""
        self.base = base
        self.kb = kb
        self.removed = set(removed)
        self.by_s: dict[Node, dict[Node, list[Node]]] = defaultdict(dict)  # subject -> predicate -> objects added
        self.by_po: dict[tuple[Node, Node], list[Node]] = defaultdict(list)
        self.by_o: dict[Node, set[Node]] = defaultdict(set)
        self._objects: dict[tuple[Node, Node], list[Node]] = {}  # a view lives for one check: memoise
        self._predicates: dict[Node, set[Node]] = {}
        self._base_po: dict[Node, dict[Node, list[Node]]] = {}  # subject -> its base triples (one lookup each)
        self._classes: dict[Node, frozenset[Node]] = {}  # node -> its classes (Validator.classes_of)
        if known is not None and known.base is base:
            for s, po in known._base_po.items():
                kept = self._base_po[s] = defaultdict(list)
                for p, os in po.items():
                    kept[p] = [o for o in os if (s, p, o) not in self.removed] if self.removed else list(os)
        for s, p, o in added:
            at = self.by_s[s]
            os = at.get(p)
            if os is None:
                at[p] = [o]
            else:
                os.append(o)
            self.by_po[(p, o)].append(s)
            self.by_o[o].add(s)

    def objects(self, s: Node, p: Node) -> list[Node]:
        key = (s, p)
        found = self._objects.get(key)
        if found is None:
            found = self._objects[key] = self._lookup_objects(s, p)
        return found

    def base_triples(self, s: Node) -> dict[Node, list[Node]]:
        """The base's triples at subject s that the change keeps, by predicate: one store lookup per subject
        (rdflib's per-pattern lookups were most of a small commit's validation)."""
        found = self._base_po.get(s)
        if found is None:
            found = self._base_po[s] = defaultdict(list)
            if self.base is not None:
                removed = self.removed
                for p, o in self.base.predicate_objects(s):
                    if not removed or (s, p, o) not in removed:
                        found[p].append(o)
        return found

    def _lookup_objects(self, s: Node, p: Node) -> list[Node]:
        at = self.by_s.get(s)
        out = list(at.get(p, ())) if at else []
        if self.base is not None:
            out += self.base_triples(s).get(p, ())
        if s in self.kb_subjects:
            out += list(self.kb.objects(s, p))
        return list(dict.fromkeys(out))

    def predicates(self, s: Node) -> set[Node]:
        out = self._predicates.get(s)
        if out is None:
            out = set(self.by_s.get(s, ()))
            if self.base is not None:
                out |= {p for p, os in self.base_triples(s).items() if os}
            self._predicates[s] = out
        return out

    def has_object_of(self, o: Node, p: Node) -> bool:
        if self.by_po.get((p, o)):
            return True
        if self.base is not None and any((s, p, o) not in self.removed for s in self.base.subjects(p, o)):
            return True
        return False

    def referrers(self, o: Node) -> set[Node]:
        """Subjects of the scene that point at o (one hop back)."""
        out = set(self.by_o.get(o, ()))
        if self.base is not None:
            out |= {s for s, p in self.base.subject_predicates(o) if (s, p, o) not in self.removed}
        return out

    @property
    def kb_subjects(self) -> set[Node]:
        cache = getattr(self.kb, "_akb_subjects", None)
        if cache is None:
            cache = set(self.kb.subjects())
            self.kb._akb_subjects = cache  # type: ignore[attr-defined]
        return cache


class Validator:
    """The compiled shapes plus the vocabulary of the ontology."""

    def __init__(self, shapes: Graph, kb: Graph) -> None:
        self.kb = kb
        self.rules = [self._compile(shapes, n) for n in shapes.subjects(RDF.type, SH.NodeShape)]
        self.classes = set(kb.subjects(RDF.type, OWL.Class)) | set(kb.subjects(RDF.type, RDFS.Datatype))
        self.properties = {
            s for t in (OWL.ObjectProperty, OWL.DatatypeProperty, RDF.Property, OWL.AnnotationProperty)
            for s in kb.subjects(RDF.type, t)
        }
        self._supers: dict[Node, set[Node]] = {}
        self._relevant = [(r, r.predicates) for r in self.rules]

    # ------------------------------------------------------------------ compiling the shapes
    def _compile(self, g: Graph, shape: Node) -> NodeRule:
        self._refuse_unsupported(g, shape)
        rule = NodeRule(name=shorten(str(shape)))
        rule.target_classes = list(g.objects(shape, SH.targetClass))
        rule.subjects_of = list(g.objects(shape, SH.targetSubjectsOf))
        rule.objects_of = list(g.objects(shape, SH.targetObjectsOf))
        rule.cls = g.value(shape, SH["class"])
        rule.message = _text(g.value(shape, SH.message))
        for ps in g.objects(shape, SH.property):
            self._refuse_unsupported(g, ps)
            path = g.value(ps, SH.path)
            if not isinstance(path, URIRef):
                raise ValueError(f"shape {rule.name}: only simple IRI paths are supported, got {path!r}")
            pr = PropertyRule(path=path)
            pr.min_count = _int(g.value(ps, SH.minCount))
            pr.max_count = _int(g.value(ps, SH.maxCount))
            pr.datatype = g.value(ps, SH.datatype)
            pr.cls = g.value(ps, SH["class"])
            pr.node_kind = g.value(ps, SH.nodeKind)
            members = g.value(ps, SH["in"])
            if members is not None:
                pr.allowed = frozenset(g.items(members))
            for kind in (SH.minInclusive, SH.maxInclusive, SH.minExclusive, SH.maxExclusive):
                v = g.value(ps, kind)
                if v is not None:
                    pr.ranges.append((kind, float(v.toPython())))
            pr.message = _text(g.value(ps, SH.message))
            rule.properties.append(pr)
        return rule

    @staticmethod
    def _refuse_unsupported(g: Graph, node: Node) -> None:
        for p in g.predicates(node):
            if p not in _SUPPORTED:
                raise ValueError(f"shapes.ttl uses {shorten(str(p))}, which affordkb's validator does not check")

    # ------------------------------------------------------------------ class reasoning
    def supers(self, cls: Node) -> set[Node]:
        """cls and every class above it by rdfs:subClassOf in the knowledge graphs."""
        out = self._supers.get(cls)
        if out is None:
            out = set(self.kb.transitive_objects(cls, RDFS.subClassOf))
            self._supers[cls] = out
        return out

    def is_instance(self, view: DataView, node: Node, cls: Node) -> bool:
        return cls in self.classes_of(view, node)

    def classes_of(self, view: DataView, node: Node) -> frozenset[Node]:
        """Every class node is an instance of in the view (its types and the classes above them), once per view."""
        found = view._classes.get(node)
        if found is None:
            found = view._classes[node] = frozenset().union(*(self.supers(t) for t in view.objects(node, _TYPE)))
        return found

    # ------------------------------------------------------------------ checking a change
    def check(self, view: DataView, added: Iterable[Triple], removed: Iterable[Triple] = ()) -> list[Violation]:
        """Violations of the change. A node is checked against the rules that the changed triples at it can
        affect; when a node's type changes, the nodes pointing at it are checked too (their sh:class)."""
        added = list(added)
        violations = self.check_vocabulary(added)
        changed: dict[Node, set[Node]] = defaultdict(set)  # node -> predicates changed at it
        for s, p, o in list(added) + list(removed):
            changed[s].add(p)
            if not isinstance(o, Literal):
                changed[o].add(p)
        for n in [n for n, ps in changed.items() if _TYPE in ps]:
            for r in view.referrers(n):
                changed[r].add(_TYPE)
        for node, preds in changed.items():
            rules = None if _TYPE in preds else [r for r, rel in self._relevant if rel & preds]
            violations += self.check_node(view, node, rules)
        return violations

    def check_vocabulary(self, triples: Iterable[Triple]) -> list[Violation]:
        """Unknown akb: classes and properties (with a suggestion), IRIs N-Triples cannot carry, and numbers
        that are not finite (on any property: shapes cover only some)."""
        out = []
        ns = str(AKB)
        clean: set[str] = set()  # IRIs found clean already (an IRI recurs: subjects, predicates, classes)
        for s, p, o in triples:
            if isinstance(o, Literal) and o.datatype in _FLOATING and not _finite(o):
                out.append(Violation(_n(s), _n(p), _n(o), f"is not a finite number: {shorten(str(o.datatype))} "
                                     "values must be finite (no INF, NaN, or a magnitude past 1.8e308)"))
            for t in (s, p, o):
                if not isinstance(t, URIRef) or (text := str(t)) in clean:
                    continue
                if not _BAD_IRI.search(text):
                    clean.add(text)
                else:
                    out.append(Violation(_n(s), _n(p), _n(o), f"the IRI <{t}> holds a space or a character "
                                         "an IRI may not (<>\"{}|^`\\ or a control character)"))
            if isinstance(p, URIRef) and str(p).startswith(ns) and p not in self.properties:
                out.append(Violation(_n(s), _n(p), _n(o), "unknown property" + _suggest(p, self.properties)))
            if p == _TYPE and isinstance(o, URIRef) and str(o).startswith(ns) and o not in self.classes:
                out.append(Violation(_n(s), "rdf:type", _n(o), "unknown category or class" + _suggest(o, self.classes)))
        return out

    def check_node(self, view: DataView, node: Node, rules: list[NodeRule] | None = None) -> list[Violation]:
        """Violations at one node, of the given rules (default: all)."""
        out: list[Violation] = []
        for rule in self.rules if rules is None else rules:
            if not self._targets(view, rule, node):
                continue
            if rule.cls is not None and not self.is_instance(view, node, rule.cls):
                why = rule.message or f"must be an instance of {shorten(str(rule.cls))}"
                out.append(Violation(_n(node), None, None, why, rule.name))
            for pr in rule.properties:
                out += self._check_property(view, rule, pr, node)
        return out

    def _targets(self, view: DataView, rule: NodeRule, node: Node) -> bool:
        if isinstance(node, Literal):
            return False
        if rule.subjects_of:
            preds = view.predicates(node)
            if any(p in preds for p in rule.subjects_of):
                return True
        if any(view.has_object_of(node, p) for p in rule.objects_of):
            return True
        return bool(rule.target_classes) and not self.classes_of(view, node).isdisjoint(rule.target_classes)

    def _check_property(self, view: DataView, rule: NodeRule, pr: PropertyRule, node: Node) -> list[Violation]:
        values = view.objects(node, pr.path)
        out = []

        def bad(value: Node | None, why: str) -> None:
            msg = f"{why} ({pr.message})" if pr.message else why
            out.append(Violation(_n(node), shorten(str(pr.path)), None if value is None else _n(value), msg, rule.name))

        if pr.min_count is not None and len(values) < pr.min_count:
            bad(None, f"needs at least {pr.min_count} value(s), has {len(values)}")
        if pr.max_count is not None and len(values) > pr.max_count:
            bad(None, f"allows at most {pr.max_count} value(s), has {len(values)}")
        for v in values:
            problem = None if pr.datatype is None else _datatype_problem(v, pr.datatype)
            if problem is not None:
                bad(v, problem)
                continue
            if pr.cls is not None and not self.is_instance(view, v, pr.cls):
                bad(v, f"is not an instance of {shorten(str(pr.cls))}")
            if pr.node_kind is not None and not _has_kind(v, pr.node_kind):
                bad(v, f"is not of node kind {shorten(str(pr.node_kind))}")
            if pr.allowed is not None and v not in pr.allowed:
                bad(v, "is not one of the allowed values")
            for kind, limit in pr.ranges:
                if not _in_range(v, kind, limit):
                    op = _RANGE_OPS[kind]
                    bad(v, f"must be {op} {limit:g}")
        return out


def _datatype_problem(v: Node, dt: URIRef) -> str | None:
    """None when v is a well-formed literal of dt, else what is wrong with it."""
    if not isinstance(v, Literal):
        return _ill_formed(dt)
    # RDF 1.1: a plain literal is an xsd:string (the store keeps them plain, as Prolog does).
    if v.datatype != dt and not (dt == _STRING and v.datatype is None and not v.language):
        return _ill_formed(dt)
    if dt == _COVARIANCE6:
        why = _covariance6_problem(str(v))
        return None if why is None else f"{_ill_formed(dt)}: {why}"
    pattern = _LEXICAL.get(dt)
    if pattern is not None:
        return None if pattern.match(str(v)) else _ill_formed(dt)
    return _ill_formed(dt) if getattr(v, "ill_typed", False) else None


def _ill_formed(dt: URIRef) -> str:
    return f"is not a well-formed {shorten(str(dt))}"


def _covariance6_problem(lex: str) -> str | None:
    """What keeps a lexical form from being an akb:Covariance6, or None."""
    words = lex.split(" ")
    if len(words) != 36:
        return f"has {len(words)} space-separated numbers, needs 36 (a 6x6 matrix, row-major)"
    ax = _COVARIANCE_AXES
    values = []
    for k, w in enumerate(words):
        where = f"entry {k + 1} [{ax[k // 6]}, {ax[k % 6]}]"
        try:
            x = float(w)
        except ValueError:
            x = None
        if x is not None and not math.isfinite(x):
            return f"{where} is {w!r}, not a finite number"
        if x is None or not _NUMBER_RE.fullmatch(w):
            return f"{where} is {w!r}, not a decimal number"
        values.append(x)
    for i in range(6):
        if values[7 * i] < 0:
            return f"the variance [{ax[i]}, {ax[i]}] is {words[7 * i]}, negative"
    tol = _COVARIANCE_SYMMETRY * max(abs(x) for x in values)
    for i in range(6):
        for j in range(i + 1, 6):
            a, b = values[6 * i + j], values[6 * j + i]
            if abs(a - b) > tol:
                return (f"not symmetric: [{ax[i]}, {ax[j]}] is {words[6 * i + j]} but [{ax[j]}, {ax[i]}] is "
                        f"{words[6 * j + i]}")
    return None


def _finite(v: Literal) -> bool:
    try:
        return math.isfinite(float(v.toPython()))
    except (TypeError, ValueError, OverflowError, ArithmeticError):
        return True  # not a number at all: the shapes' datatype checks say so where it matters


def _has_kind(v: Node, kind: URIRef) -> bool:
    return isinstance(v, _KINDS[kind])


def _in_range(v: Node, kind: URIRef, limit: float) -> bool:
    if not isinstance(v, Literal):
        return False
    try:
        x = float(v.toPython())
    except (TypeError, ValueError):
        return False
    if kind == _MIN_INCL:
        return x >= limit
    if kind == _MAX_INCL:
        return x <= limit
    if kind == _MIN_EXCL:
        return x > limit
    return x < limit


def _int(v: Node | None) -> int | None:
    return None if v is None else int(v.toPython())


def _text(v: Node | None) -> str | None:
    return None if v is None else str(v)


def _n(t: Node) -> str:
    if isinstance(t, URIRef):
        return shorten(str(t))
    if isinstance(t, BNode):
        return f"_:{t}"
    if isinstance(t, Literal):
        if t.datatype is not None and not t.language:
            return f'"{t}"^^{shorten(str(t.datatype))}'
        return t.n3()
    return str(t)


def _suggest(term: URIRef, known: set[Node]) -> str:
    names = {shorten(str(k)): k for k in known if str(k).startswith(str(AKB))}
    close = difflib.get_close_matches(shorten(str(term)), list(names), n=1, cutoff=0.75)
    return f" (did you mean {close[0]}?)" if close else ""


__all__ = ["DataView", "Validator", "XSD"]
