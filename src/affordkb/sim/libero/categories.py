"""LIBERO's object categories (asset names) as our classes: kb/libero.ttl's akb:liberoCategory, read once."""

from __future__ import annotations

import logging
from functools import lru_cache

from rdflib import RDFS, Literal

from affordkb.kb.namespace import AKB

GENERIC = "PhysicalObject"  # the class of a LIBERO object the knowledge base does not know
log = logging.getLogger(__name__)


@lru_cache(maxsize=1)
def _classes() -> dict[str, tuple[str, str]]:
    from affordkb.kb.store import knowledge_graph

    kb = knowledge_graph()
    out = {}
    for cls, name in kb.subject_objects(AKB.liberoCategory):
        label = kb.value(cls, RDFS.label)
        out[str(name)] = (str(cls).split("#")[-1], str(label) if isinstance(label, Literal) else str(name))
    return out


def known() -> dict[str, str]:
    """Every LIBERO category the knowledge base names -> its class's local name."""
    return {k: v[0] for k, v in _classes().items()}


_warned: set[str] = set()


def class_of(libero_category: str) -> tuple[str, str]:
    """(class local name, label) of a LIBERO category; an unknown one is a physical object, with a warning (once)."""
    found = _classes().get(libero_category)
    if found is not None:
        return found
    if libero_category not in _warned:
        _warned.add(libero_category)
        log.warning("LIBERO category %r is not in the knowledge base (kb/libero.ttl): perceived as a generic "
                    "physical object", libero_category)
    return GENERIC, "physical object"
