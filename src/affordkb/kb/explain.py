"""Proof trees from explain/2, drawn as indented text."""

from __future__ import annotations

from typing import Any

from rdflib import Literal, URIRef

from affordkb.kb.namespace import shorten
from affordkb.kb.terms import Term

_INFIX = {":": ":", "-": "-", ",": ", ", "=": " = ", "==": " == ", "@>=": " @>= ", ">": " > ", "<": " < "}


def show(value: Any) -> str:
    """A value as a user reads it: akb:mug0, 0.85, risk(akb:cup1, 0.85, 0.8)."""
    if isinstance(value, URIRef):
        return shorten(str(value))
    if isinstance(value, Literal):
        return value.n3()
    if isinstance(value, Term):
        if value.name == "^^" and len(value.args) == 2:
            return show(value.args[0])
        if value.name in _INFIX and len(value.args) == 2:
            a, b = (show(x) for x in value.args)
            return f"({a}, {b})" if value.name == "," else f"{a}{_INFIX[value.name]}{b}"
        if value.name in ("\\+",) and len(value.args) == 1:
            return f"\\+ {show(value.args[0])}"
        return f"{value.name}({', '.join(show(a) for a in value.args)})"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list):
        return "[" + ", ".join(show(v) for v in value) + "]"
    if isinstance(value, float):
        return f"{value:g}"
    if value is None:
        return "_"
    return str(value)


def render_proof(proof: Any, indent: int = 0) -> str:
    """The proof of explain/2 (a list of proof(Goal, Why) nodes) as an indented tree."""
    lines: list[str] = []
    _render(proof, indent, lines)
    return "\n".join(lines)


def _render(node: Any, depth: int, lines: list[str]) -> None:
    if isinstance(node, list):
        for n in node:
            _render(n, depth, lines)
        return
    if not (isinstance(node, Term) and node.name == "proof"):
        lines.append("  " * depth + show(node))
        return
    goal, why = node.args
    pad = "  " * depth
    if isinstance(why, Term) and why.name == "rule":
        lines.append(f"{pad}{show(goal)}  because")
        _render(why.args[0], depth + 1, lines)
    elif why == "triple":
        if isinstance(goal, Term) and len(goal.args) == 3:
            s, p, o = goal.args
            lines.append(f"{pad}[triple] {show(s)} {show(p)} {show(o)}")
        else:
            lines.append(f"{pad}[triple] {show(goal)}")
    else:
        lines.append(f"{pad}[computed] {show(goal)}")
