"""Values describing an object model: primitives grouped into parts, bodies, joints and KB facts."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from affordkb.objects.materials import Material

SYMMETRIES = ("none", "rotational", "mirror")
PART_CLASSES = ("Handle", "Body", "Blade", "Neck", "Rim", "Head", "Lid", "Door", "Compartment", "Tip")

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]  # (w, x, y, z), MuJoCo's order


@dataclass(frozen=True)
class Primitive:
    """One MuJoCo primitive geom.

    Attributes:
        kind: "box", "cylinder", "sphere" or "capsule".
        size: MuJoCo size (box: half-extents; cylinder/capsule: radius, half-length; sphere: radius).
        pos: Position in its body's frame (m).
        quat: Orientation in its body's frame (w, x, y, z).
    """

    kind: str
    size: tuple[float, ...]
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Part:
    """A named part: a group of primitives of one material and one part class."""

    name: str
    part_class: str
    material: Material
    primitives: tuple[Primitive, ...]
    body: str = "main"

    def __post_init__(self) -> None:
        if self.part_class not in PART_CLASSES:
            raise ValueError(f"unknown part class {self.part_class!r}; known: {PART_CLASSES}")


@dataclass(frozen=True)
class Joint:
    """A joint of a fixture's moving body (hinge or slide) with its range and open/closed thresholds."""

    kind: str  # "hinge" or "slide"
    axis: Vec3
    pos: Vec3
    range: tuple[float, float]
    open_above: float  # |q| above this counts as Open (LIBERO judges by joint position)
    closed_below: float  # |q| below this counts as Close
    damping: float = 0.5
    frictionloss: float = 0.05


@dataclass(frozen=True)
class Body:
    """A rigid body of a model; the root body is "main", children move through their joint."""

    name: str
    pos: Vec3 = (0.0, 0.0, 0.0)
    quat: Quat = (1.0, 0.0, 0.0, 0.0)
    joint: Joint | None = None
    parent: str = "main"


@dataclass(frozen=True)
class Region:
    """An axis-aligned box region in a body's frame (inside a container or fixture), for In()."""

    name: str
    lo: Vec3
    hi: Vec3
    body: str = "main"
    closed: bool = False  # a lid or shell above: what goes in must fit under ``hi``


@dataclass(frozen=True)
class ConvexPiece:
    """A convex collision piece for FCL (``fcl.Convex``): vertices in the object frame and the part."""

    part: str
    vertices: np.ndarray  # (n, 3)


@dataclass(frozen=True)
class PartFacts:
    name: str
    part_class: str
    mass: float
    com: Vec3
    material: str
    friction: float


@dataclass(frozen=True)
class ObjectFacts:
    """What the knowledge base is told about a model (all in the object frame, SI units).

    ``dimensions`` is the extent (x, y, z) of the axis-aligned bounding box; ``bbox_lo``/``bbox_hi``
    are its corners. The object frame's origin is at the centre of the bottom face.
    """

    name: str
    category: str
    parts: tuple[tuple[str, str], ...]
    mass: float
    com: Vec3
    dimensions: Vec3
    bbox_lo: Vec3
    bbox_hi: Vec3
    symmetry: str
    movable: bool
    part_facts: tuple[PartFacts, ...]


@dataclass(frozen=True)
class ObjectModel:
    """A parametric object built by a category builder.

    Attributes:
        name: Instance name, unique in a scene (``mug0``); becomes the MuJoCo name prefix.
        category: Ontology class local name (``Mug``).
        parts: The parts, each with its primitives.
        bodies: Extra bodies of a fixture (door, drawer); the root "main" is implicit.
        movable: True for free objects (free joint), False for fixtures fixed to the table.
        symmetry: "none", "rotational" or "mirror".
        dims: The size parameters the model was built from.
        regions: Interior regions (for In() and placing inside).
        variant: "", "slippery", "small", "soft" or "deformable" (a flexcomp soft body, one-box models only).
        friction_scale, density_scale: Per-trial factors the materials were built with.
    """

    name: str
    category: str
    parts: tuple[Part, ...]
    bodies: tuple[Body, ...] = ()
    movable: bool = True
    symmetry: str = "none"
    dims: dict[str, float] = field(default_factory=dict)
    regions: tuple[Region, ...] = ()
    variant: str = ""
    friction_scale: float = 1.0
    density_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.symmetry not in SYMMETRIES:
            raise ValueError(f"unknown symmetry {self.symmetry!r}; known: {SYMMETRIES}")
        names = [p.name for p in self.parts]
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: duplicate part names {names}")
        bodies = {"main"} | {b.name for b in self.bodies}
        for p in self.parts:
            if p.body not in bodies:
                raise ValueError(f"{self.name}: part {p.name} on unknown body {p.body}")

    def part(self, name: str) -> Part:
        for p in self.parts:
            if p.name == name:
                return p
        raise KeyError(f"{self.name} has no part {name!r}; parts: {[p.name for p in self.parts]}")

    def body(self, name: str) -> Body:
        if name == "main":
            return Body("main", parent="")
        for b in self.bodies:
            if b.name == name:
                return b
        raise KeyError(f"{self.name} has no body {name!r}")

    def region(self, name: str) -> Region:
        for r in self.regions:
            if r.name == name:
                return r
        raise KeyError(f"{self.name} has no region {name!r}; regions: {[r.name for r in self.regions]}")

    @property
    def facts(self) -> ObjectFacts:
        from affordkb.objects import facts

        return facts.object_facts(self)

    def convex_pieces(self) -> list[ConvexPiece]:
        from affordkb.objects import facts

        return facts.convex_pieces(self)

    def body_transform(self, body: str) -> np.ndarray:
        """Pose of a body in the object frame with every joint at zero (closed)."""
        from affordkb.objects import frames

        return frames.body_transform(self, body)
