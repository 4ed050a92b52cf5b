"""Object models with named parts, built from a registry keyed by ontology category name."""

from affordkb.objects.model import (
    PART_CLASSES,
    SYMMETRIES,
    Body,
    ConvexPiece,
    Joint,
    ObjectFacts,
    ObjectModel,
    Part,
    PartFacts,
    Primitive,
    Region,
)
from affordkb.objects.registry import VARIANTS, categories, category, make_object, register

__all__ = [
    "PART_CLASSES",
    "SYMMETRIES",
    "VARIANTS",
    "Body",
    "ConvexPiece",
    "Joint",
    "ObjectFacts",
    "ObjectModel",
    "Part",
    "PartFacts",
    "Primitive",
    "Region",
    "categories",
    "category",
    "make_object",
    "register",
]
