"""Prolog goals built from Python values, quoted as Prolog reads them.

A goal sent to the engine is text. Put together with f-strings, a name with a quote in it ends the atom early,
a backslash starts an escape, and a name that begins with a capital letter (or an unquoted ``_``) is read as a
variable: the goal means something else than was meant, or does not parse. :func:`goal` writes every value in
the syntax that reads back as that value:

- ``str`` (an IRI such as rdflib's URIRef, a local name, any text) -> a quoted atom: ``'mug0'``,
  ``'https://w3id.org/affordkb#PouringTask'``, ``'it\\'s'``; backslashes and quotes escaped, control characters
  as escapes, other characters (any Unicode) as they are;
- ``int`` and ``float`` -> numbers (``-3``, ``0.25``, ``1.0e-5``; infinities and NaN as SWI-Prolog writes them);
  ``bool`` -> the atoms ``true`` and ``false``;
- ``list`` and ``tuple`` -> Prolog lists;
- :class:`Var` -> a variable by its name (``Var("P")`` -> ``P``; ``Var("_")`` is anonymous);
- :class:`~affordkb.kb.terms.Term` (what compound answers come back as) -> a compound term, its arguments
  written by the same rules: ``Term("risk", (Var("T"), Var("R"), Var("Th")))`` -> ``risk(T, R, Th)``.

``goal("grasp_part", task, "mug0", Var("P"))`` -> ``grasp_part('https://w3id.org/affordkb#PouringTask', 'mug0', P)``.
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass

from rdflib import Literal

from affordkb.kb.terms import Term

_VARIABLE = re.compile(r"[A-Z_][A-Za-z0-9_]*\Z")
_PLAIN_NAME = re.compile(r"[a-z][A-Za-z0-9_]*\Z")  # a functor that needs no quotes
# Inside quotes: the two characters that end or escape, and control characters (written as escapes so that
# the goal is one line, whatever the reader's flags say about newlines in quoted text).
_ESCAPES = {"\\": "\\\\", "'": "\\'", "\n": "\\n", "\t": "\\t", "\r": "\\r"}


@dataclass(frozen=True)
class Var:
    """A Prolog variable in a goal, by name (``P``, ``Ids``, ``_`` for an anonymous one)."""

    name: str

    def __post_init__(self) -> None:
        if not _VARIABLE.match(self.name):
            raise ValueError(f"not a Prolog variable name: {self.name!r} (a capital letter or _ first, then letters, "
                             "digits or _)")

    def __str__(self) -> str:
        return self.name


def atom(text: str) -> str:
    """A quoted Prolog atom of ``text``: ``it's`` -> ``'it\\'s'``."""
    return "'" + "".join(_ESCAPES.get(c) or _control(c) or c for c in text) + "'"


def _control(c: str) -> str | None:
    code = ord(c)
    return f"\\x{code:x}\\" if code < 0x20 or code == 0x7F else None


def number(x: numbers.Real) -> str:
    """A Prolog number: an integer as written, a float as Python writes it back (which SWI-Prolog reads as the
    same float), infinities and NaN in SWI-Prolog's syntax."""
    if isinstance(x, numbers.Integral):
        return str(int(x))
    f = float(x)
    if math.isnan(f):
        return "1.5NaN"
    if math.isinf(f):
        return "1.0Inf" if f > 0 else "-1.0Inf"
    return repr(f)


def term(value: object) -> str:
    """A Python value as Prolog text, by the rules in the module's docstring."""
    if isinstance(value, Var):
        return value.name
    if isinstance(value, Term):
        return goal(value.name, *value.args)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, Literal):  # a str too, but its lexical form is not its value
        raise TypeError(f"a literal has no one Prolog form: pass its value ({value.toPython()!r}) or its text "
                        f"(str) instead of {value.n3()}")
    if isinstance(value, str):
        return atom(value)
    if isinstance(value, numbers.Real):
        return number(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(term(v) for v in value) + "]"
    raise TypeError(f"no Prolog term for a {type(value).__name__}: {value!r}")


def goal(name: str, *args: object) -> str:
    """The goal (or compound term) ``name(args...)``; an atom ``name`` without arguments."""
    functor = name if _PLAIN_NAME.match(name) else atom(name)
    return f"{functor}({', '.join(term(a) for a in args)})" if args else functor


def conj(*goals: str) -> str:
    """Goals proved one after the other: ``a, b``."""
    return ", ".join(goals)
