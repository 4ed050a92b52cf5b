"""Materials of object parts and the object variants that change how a model is built, kept as data.

``materials.json`` beside this module holds each material's density, friction and colour, and the factors of
the variants "slippery" (friction) and "small" (size). How the simulator makes a "soft" or "deformable"
object (contact softness, a flexcomp) is the simulator's business: ``sim/params.json``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

MATERIALS_FILE = Path(__file__).with_name("materials.json")


@dataclass(frozen=True)
class Material:
    """A part's material: density (kg/m^3), sliding friction and colour."""

    name: str
    density: float
    friction: float
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Materials:
    """The materials by name and the build factors of each variant (``friction_scale``, ``size_scale``)."""

    materials: dict[str, Material] = field(default_factory=dict)
    variants: dict[str, dict[str, float]] = field(default_factory=dict)

    def material(self, name: str) -> Material:
        try:
            return self.materials[name]
        except KeyError:
            raise KeyError(f"unknown material {name!r}; known: {sorted(self.materials)}") from None


def _tuples(d: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if not k.startswith("_")}


def load_materials(path: Path | str = MATERIALS_FILE) -> Materials:
    """Reads a materials file (the packaged ``materials.json`` by default)."""
    raw = json.loads(Path(path).read_text())
    return Materials(
        materials={n: Material(name=n, **_tuples(m)) for n, m in raw.get("materials", {}).items()
                   if not n.startswith("_")},
        variants={n: v for n, v in raw.get("variants", {}).items() if not n.startswith("_")},
    )


@lru_cache(maxsize=1)
def default_materials() -> Materials:
    """The packaged materials, read once."""
    return load_materials()
