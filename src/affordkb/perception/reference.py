"""What the words after a noun say about which object is meant: "the bowl between the plate and the ramekin", "the
bowl on the left"; and a landmark's own side word ("the left plate").

:func:`where` reads such a phrase into the term rules/reference.pl's ``referent/3`` decides over the scene
graph (``between(A, B)``, ``next_to(L)``, ``on(L)``, ``in(L)``, ``centre``), its landmarks still as words;
:func:`phrase_after` finds the phrase in an instruction. Which perceived object a landmark's words name is
grounded by the caller (the category, then the one perceived object of it).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_THE = r"(?:the\s+)?"
SIDES = ("left", "right", "front", "back", "middle")  # as the robot sees the table: rules/reference.pl side/1
# Most specific first: "in the top layer of the wooden cabinet" before "in the ...", "on top of" before "on".
_FORMS = (
    ("side", re.compile(r"^(?:on|at|in|to)\s+the\s+(?P<a>" + "|".join(SIDES) + r")$")),
    ("centre", re.compile(rf"^(?:from|at|on|in)\s+{_THE}(?:\w+\s+)?table\s+cent(?:er|re)$")),
    ("between", re.compile(rf"^between\s+{_THE}(?P<a>.+?)\s+and\s+{_THE}(?P<b>.+)$")),
    ("next_to", re.compile(rf"^(?:next\s+to|beside|near)\s+{_THE}(?P<a>.+)$")),
    ("in", re.compile(rf"^in(?:side)?\s+{_THE}(?:\w+\s+(?:layer|drawer|shelf|compartment)\s+of\s+{_THE})?(?P<a>.+)$")),
    ("on", re.compile(rf"^on\s+(?:top\s+of\s+)?{_THE}(?P<a>.+)$")),
)
# Where the description of the object ends and the rest of the instruction goes on.
_END = re.compile(r"\s+and\s+(?:place|put|pick|move|set|then)\b.*$")


@dataclass(frozen=True)
class Where:
    """A described place: ``relation`` (between, next_to, on, in, centre) and its landmarks' words."""

    relation: str
    landmarks: tuple[str, ...] = ()


def where(phrase: str) -> Where | None:
    """The place a phrase describes ("between the plate and the ramekin"), or None when it describes none."""
    text = " ".join(phrase.lower().replace(",", " ").split())
    for relation, pattern in _FORMS:
        m = pattern.match(text)
        if m:
            return Where(relation, tuple(v for k, v in sorted(m.groupdict().items()) if v))
    return None


def side_of(words: str) -> tuple[str | None, str]:
    """A landmark's side word and noun: "left plate" -> ("left", "plate"); "plate" -> (None, "plate")."""
    first, _, rest = words.strip().partition(" ")
    return (first, rest) if first in SIDES and rest else (None, words.strip())


def phrase_after(instruction: str, noun: str) -> str:
    """The words that follow ``noun`` in ``instruction`` up to where the instruction goes on to another action
    ("Pick the akita black bowl next to the plate and place it on the plate", "akita black bowl" -> "next to the
    plate"); "" when the noun is not in it."""
    text = " ".join(instruction.lower().split())
    i = text.find(noun.lower())
    if i < 0:
        return ""
    return _END.sub("", text[i + len(noun):]).strip()
