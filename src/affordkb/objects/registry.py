"""Registry of object categories: each maps a category name to a builder and its size ranges."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from affordkb.objects.materials import Material, Materials, default_materials
from affordkb.objects.model import Body, ObjectModel, Part, Region

VARIANTS = ("", "slippery", "small", "soft", "deformable")


@dataclass
class Kit:
    """What a builder gets: the instance name, sampled dims and materials adjusted for the variant."""

    name: str
    category: str
    dims: dict[str, float]
    materials: Materials
    variant: str = ""
    friction_scale: float = 1.0
    density_scale: float = 1.0

    def __getitem__(self, key: str) -> float:
        return self.dims[key]

    def mat(self, name: str) -> Material:
        m = self.materials.material(name)
        f = self.friction_scale * self.materials.variants.get(self.variant, {}).get("friction_scale", 1.0)
        if f == 1.0 and self.density_scale == 1.0:
            return m
        return replace(m, friction=m.friction * f, density=m.density * self.density_scale)

    def model(
        self,
        parts: list[Part],
        *,
        symmetry: str = "none",
        bodies: tuple[Body, ...] = (),
        regions: tuple[Region, ...] = (),
        movable: bool = True,
    ) -> ObjectModel:
        return ObjectModel(
            name=self.name,
            category=self.category,
            parts=tuple(parts),
            bodies=tuple(bodies),
            movable=movable,
            symmetry=symmetry,
            dims=dict(self.dims),
            regions=tuple(regions),
            variant=self.variant,
            friction_scale=self.friction_scale,
            density_scale=self.density_scale,
        )


Builder = Callable[[Kit], ObjectModel]


@dataclass(frozen=True)
class Category:
    """A registered category: builder, size ranges (m) and whether it is a fixture."""

    name: str
    build: Builder
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    fixture: bool = False
    # Length-like dims scale with the "small" variant; counts and angles do not.
    unscaled: tuple[str, ...] = ()


_REGISTRY: dict[str, Category] = {}


def register(name: str, *, fixture: bool = False, unscaled: tuple[str, ...] = (), **ranges: tuple[float, float]):
    """Decorator registering a builder under an ontology category name with its size ranges."""

    def deco(fn: Builder) -> Builder:
        if name in _REGISTRY:
            raise ValueError(f"category {name!r} registered twice")
        _REGISTRY[name] = Category(name=name, build=fn, ranges=dict(ranges), fixture=fixture, unscaled=unscaled)
        return fn

    return deco


def _load_builders() -> None:
    # Importing the modules registers their builders.
    from affordkb.objects import containers, fixtures, kitchen, tools  # noqa: F401


def categories(*, fixtures: bool | None = None) -> list[str]:
    """Registered category names (all, only fixtures, or only movable objects)."""
    _load_builders()
    return sorted(n for n, c in _REGISTRY.items() if fixtures is None or c.fixture == fixtures)


def category(name: str) -> Category:
    _load_builders()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown object category {name!r}; known: {', '.join(sorted(_REGISTRY))}") from None


def sample_dims(cat: Category, rng: np.random.Generator | None) -> dict[str, float]:
    """Dims drawn uniformly from the category's ranges (mid-range without a generator)."""
    out = {}
    for key in sorted(cat.ranges):  # sorted: the same seed gives the same shape whatever the dict order
        lo, hi = cat.ranges[key]
        out[key] = float((lo + hi) / 2 if rng is None else rng.uniform(lo, hi))
    return out


def make_object(
    category_name: str,
    name: str | None = None,
    *,
    seed: int | None = None,
    rng: np.random.Generator | None = None,
    dims: dict[str, float] | None = None,
    variant: str = "",
    materials: Materials | None = None,
    friction_scale: float = 1.0,
    density_scale: float = 1.0,
) -> ObjectModel:
    """Builds an object model of a category.

    Args:
        category_name: Ontology class local name, e.g. "Mug".
        name: Instance name (default: lower-case category + "0").
        seed: Seed for the size draw (ignored when ``rng`` is given); None and no rng gives mid-range sizes.
        rng: Generator to draw sizes from.
        dims: Explicit size values overriding the draw.
        variant: "" (default), "slippery" (low friction), "small" (half size) or "soft" (compliant
            contacts that give way by millimetres under a grip; not a deformable mesh) or "deformable" (a
            MuJoCo flexcomp soft body; only for models made of one box, e.g. Butter).
        materials: Materials and variant factors (default: the packaged ``objects/materials.json``).
        friction_scale: Factor on every part's friction (per-trial randomisation).
        density_scale: Factor on every part's density, hence on the mass.

    Raises:
        KeyError: Unknown category (the message lists the known ones).
        ValueError: Unknown variant or dimension name.
    """
    cat = category(category_name)
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}; known: {VARIANTS}")
    materials = materials or default_materials()
    if rng is None and seed is not None:
        rng = np.random.default_rng(seed)
    d = sample_dims(cat, rng)
    scale = materials.variants.get(variant, {}).get("size_scale", 1.0)
    if scale != 1.0:  # the variant scales drawn sizes; sizes given in ``dims`` are taken as they are
        d = {k: (v if k in cat.unscaled else v * scale) for k, v in d.items()}
    for key, value in (dims or {}).items():
        if key not in cat.ranges:
            raise ValueError(f"{category_name} has no dimension {key!r}; known: {sorted(cat.ranges)}")
        d[key] = float(value)
    kit = Kit(name=name or f"{category_name.lower()}0", category=category_name, dims=d, materials=materials,
              variant=variant, friction_scale=friction_scale, density_scale=density_scale)
    model = cat.build(kit)
    if variant == "deformable" and not is_single_box(model):
        raise ValueError(f"variant 'deformable' needs a model of one box; {category_name} is not")
    return model


def is_single_box(model: ObjectModel) -> bool:
    """One part of one axis-aligned box on the main body: what the "deformable" variant can turn into a flex."""
    if len(model.parts) != 1 or model.bodies:
        return False
    prims = model.parts[0].primitives
    return len(prims) == 1 and prims[0].kind == "box" and prims[0].quat == (1.0, 0.0, 0.0, 0.0)
