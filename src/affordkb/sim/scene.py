"""Seeded scene layouts: objects on table regions, inside fixtures, and clutter around a target.

A :class:`SceneLayout` is a plain value (models and initial poses). The same seed and the same calls
give the same layout, and an environment reset to a layout always starts from the same qpos.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

import numpy as np

from affordkb.objects import ObjectModel, categories, category, make_object
from affordkb.objects.facts import object_facts
from affordkb.objects.frames import body_transform
from affordkb.objects.shapes import yaw_quat
from affordkb.sim.params import SimParams, default_params

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

# Categories small enough to stand around a target on a 0.8 m table.
DISTRACTORS = (
    "Box", "Can", "Cup", "Bottle", "Butter", "Bowl", "Knife", "Screwdriver", "Spatula", "CookieBox", "Mug",
    "WineBottle",
)


class PlacementError(RuntimeError):
    """No collision-free pose was found for an object."""


@dataclass(frozen=True)
class Placement:
    """Initial pose of an object's root body in the world frame and what it stands on."""

    name: str
    pos: Vec3
    quat: Quat
    support: str = "table"  # "table" or "<fixture>/<region>"


@dataclass(frozen=True)
class Told:
    """What a scene's description tells the robot of one named object: its category and the box on the table
    (world x, y) it was put in, as the description states it (a task's region, a spot, a fixture's inside), not
    where it came to lie. Perception names what it sees from this (perception.association); distractors are not
    told, the robot names them itself."""

    name: str
    category: str
    lo: tuple[float, float]
    hi: tuple[float, float]


@dataclass(frozen=True)
class SceneLayout:
    """Models and their initial poses; fixtures included (their joints start closed). ``told``: what the
    scene's description says of its named objects (see :class:`Told`)."""

    seed: int
    models: tuple[ObjectModel, ...]
    placements: tuple[Placement, ...]
    target: str | None = None
    table_top: float = 0.8
    told: tuple[Told, ...] = ()

    def model(self, name: str) -> ObjectModel:
        for m in self.models:
            if m.name == name:
                return m
        raise KeyError(f"no object {name!r} in the scene; objects: {[m.name for m in self.models]}")

    def placement(self, name: str) -> Placement:
        for p in self.placements:
            if p.name == name:
                return p
        raise KeyError(f"no object {name!r} in the scene")

    @property
    def names(self) -> list[str]:
        return [m.name for m in self.models]

    def told_of(self, name: str) -> Told | None:
        return next((t for t in self.told if t.name == name), None)

    def with_told_on(self, name: str, host: str, category: str) -> SceneLayout:
        """The layout telling of ``name`` (of ``category``) what it tells of ``host``, which it stands on."""
        h = self.told_of(host)
        if h is None:
            return self
        return dataclasses.replace(self, told=self.told + (Told(name, category, h.lo, h.hi),))

    def to_json(self) -> str:
        """The layout as JSON: enough to rebuild every model and pose exactly (see :meth:`from_json`)."""
        objects = []
        for m in self.models:
            p = self.placement(m.name)
            objects.append({
                "name": m.name, "category": m.category, "dims": m.dims, "variant": m.variant,
                "friction_scale": m.friction_scale, "density_scale": m.density_scale,
                "pos": list(p.pos), "quat": list(p.quat), "support": p.support,
            })
        return json.dumps({"seed": self.seed, "target": self.target, "table_top": self.table_top,
                           "objects": objects, "told": [dataclasses.asdict(t) for t in self.told]}, indent=1)

    @classmethod
    def from_json(cls, text: str) -> SceneLayout:
        raw = json.loads(text)
        models, placements = [], []
        for o in raw["objects"]:
            models.append(make_object(o["category"], o["name"], dims=o["dims"], variant=o["variant"],
                                      friction_scale=o["friction_scale"], density_scale=o["density_scale"]))
            placements.append(Placement(o["name"], tuple(o["pos"]), tuple(o["quat"]), o["support"]))
        told = tuple(Told(t["name"], t["category"], tuple(t["lo"]), tuple(t["hi"])) for t in raw.get("told", ()))
        return cls(seed=raw["seed"], models=tuple(models), placements=tuple(placements), target=raw["target"],
                   table_top=raw["table_top"], told=told)


def _footprint(model: ObjectModel, x: float, y: float, yaw: float, grow: float = 0.0) -> np.ndarray:
    """Corners (4, 2) of the model's bounding rectangle on the table, world frame, grown by ``grow``."""
    f = object_facts(model)
    lo = np.array(f.bbox_lo[:2]) - grow
    hi = np.array(f.bbox_hi[:2]) + grow
    corners = np.array([[lo[0], lo[1]], [hi[0], lo[1]], [hi[0], hi[1]], [lo[0], hi[1]]])
    c, s = np.cos(yaw), np.sin(yaw)
    return corners @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def _radius(model: ObjectModel) -> float:
    """How far the model's footprint reaches from its origin on the table."""
    f = object_facts(model)
    return float(np.hypot(*np.max(np.abs([f.bbox_lo[:2], f.bbox_hi[:2]]), axis=0)))


def _overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex polygons."""
    for poly in (a, b):
        for i in range(len(poly)):
            edge = poly[(i + 1) % len(poly)] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            pa, pb = a @ axis, b @ axis
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


@dataclass
class _Placed:
    model: ObjectModel
    placement: Placement
    footprint: np.ndarray
    support: str


@dataclass
class SceneBuilder:
    """Places objects one by one, each on a free spot, drawing sizes and poses from one seed.

    Example:
        >>> b = SceneBuilder(seed=3)
        >>> b.add_fixture("Microwave", xy=(0.15, 0.22))
        >>> mug = b.add("Mug", region="center")
        >>> b.clutter(around=mug, count=6)
        >>> layout = b.build()
    """

    seed: int = 0
    params: SimParams = field(default_factory=default_params)
    randomize: bool = False  # draw per-object friction and density factors (params.scene.randomize)

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self._placed: list[_Placed] = []
        self._counts: dict[str, int] = {}
        self._told: list[Told] = []
        self.target: str | None = None

    # -- naming -----------------------------------------------------------------------------------
    def _make(self, cat: str, name: str, dims=None, variant: str = "") -> ObjectModel:
        scales = {}
        if self.randomize:
            r = self.params.scene.randomize
            scales = {"friction_scale": float(self.rng.uniform(*r["friction"])),
                      "density_scale": float(self.rng.uniform(*r["density"]))}
        return make_object(cat, name, rng=self.rng, dims=dims, variant=variant, **scales)

    def _name(self, cat: str, name: str | None) -> str:
        if name is not None:
            if any(p.model.name == name for p in self._placed):
                raise ValueError(f"object name {name!r} used twice")
            return name
        i = self._counts.get(cat, 0)
        while any(p.model.name == f"{cat.lower()}{i}" for p in self._placed):
            i += 1
        self._counts[cat] = i + 1
        return f"{cat.lower()}{i}"

    def _free(self, fp: np.ndarray, support: str) -> bool:
        return not any(p.support == support and _overlap(fp, p.footprint) for p in self._placed)

    def _under_hand(self, model: ObjectModel, x: float, y: float, z: float, yaw: float) -> bool:
        """True when a piece of the model placed there would reach into the hand at its home pose."""
        k = self.params.scene.arm_keepout
        (x0, x1), (y0, y1) = k["x"], k["y"]
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        for piece in model.convex_pieces():
            v = piece.vertices @ rot.T + np.array([x, y, z])
            if v[:, 2].max() <= k["above_z"]:
                continue
            if v[:, 0].max() > x0 and v[:, 0].min() < x1 and v[:, 1].max() > y0 and v[:, 1].min() < y1:
                return True
        return False

    @property
    def _top(self) -> float:
        return self.params.table.top_z

    # -- adding -----------------------------------------------------------------------------------
    def add_fixture(
        self, category_name: str, name: str | None = None, *, xy: tuple[float, float], yaw: float = 0.0,
        dims: dict[str, float] | None = None, told: tuple[tuple[float, float], tuple[float, float]] | None = None,
    ) -> str:
        """Adds a fixture (fixed to the table) at a given spot; its front faces the robot at yaw 0. ``told``: the
        box ((x0, x1), (y0, y1)) the scene's description puts it in (default: the spot)."""
        if not category(category_name).fixture:
            raise ValueError(f"{category_name} is not a fixture; fixtures: {categories(fixtures=True)}")
        name = self._name(category_name, name)
        model = self._make(category_name, name, dims)
        fp = _footprint(model, xy[0], xy[1], yaw, self.params.scene.placement_gap / 2)
        if not self._free(fp, "table") or self._under_hand(model, xy[0], xy[1], self._top, yaw):
            raise PlacementError(f"fixture {name} at {xy} overlaps an object already placed or the arm")
        pl = Placement(name, (float(xy[0]), float(xy[1]), self._top), yaw_quat(yaw), "table")
        self._placed.append(_Placed(model, pl, fp, "table"))
        self._tell(model, told if told is not None else ((xy[0], xy[0]), (xy[1], xy[1])))
        return name

    def _tell(self, model: ObjectModel, box: tuple[tuple[float, float], tuple[float, float]]) -> None:
        """Record what the robot is told of ``model``: the box ((x0, x1), (y0, y1)) it was put in."""
        (x0, x1), (y0, y1) = box
        self._told.append(Told(model.name, model.category, (float(x0), float(y0)), (float(x1), float(y1))))

    def add(
        self,
        category_name: str,
        name: str | None = None,
        *,
        region: str = "table",
        inside: tuple[str, str] | None = None,
        xy: tuple[float, float] | None = None,
        yaw: float | None = None,
        dims: dict[str, float] | None = None,
        variant: str = "",
        model: ObjectModel | None = None,
        told: tuple[tuple[float, float], tuple[float, float]] | None = None,
    ) -> str:
        """Adds a movable object on a table region, at a given spot, or inside a fixture's region.

        ``told`` is the box ((x0, x1), (y0, y1)) the scene's description puts it in, when a spot ``xy`` was drawn
        from one (a task's region); else the robot is told the region, the spot or the fixture it is inside.

        Returns:
            The object's name.

        Raises:
            PlacementError: No free spot after ``params.scene.max_tries`` draws.
        """
        if category(category_name).fixture:
            raise ValueError(f"{category_name} is a fixture: use add_fixture")
        name = self._name(category_name, name)
        if model is None:
            model = self._make(category_name, name, dims, variant)
        if inside is not None:
            name = self._add_inside(model, inside, yaw)
            host = next((t for t in self._told if t.name == inside[0]), None) if told is None else None
            if host is not None:  # inside the fixture the robot was told of: within its footprint's reach
                r = _radius(next(p.model for p in self._placed if p.model.name == inside[0]))
                told = ((host.lo[0] - r, host.hi[0] + r), (host.lo[1] - r, host.hi[1] + r))
            if told is not None:
                self._tell(model, told)
            return name
        gap = self.params.scene.placement_gap / 2
        (x0, x1), (y0, y1) = self.params.region(region)
        if told is None:
            told = ((x0, x1), (y0, y1)) if xy is None else ((xy[0], xy[0]), (xy[1], xy[1]))
        for _ in range(self.params.scene.max_tries):
            x, y = xy if xy is not None else (self.rng.uniform(x0, x1), self.rng.uniform(y0, y1))
            a = float(self.rng.uniform(0, 2 * np.pi)) if yaw is None else yaw
            fp = _footprint(model, x, y, a, gap)
            if self._free(fp, "table") and not self._under_hand(model, x, y, self._top, a):
                self._tell(model, told)
                return self._commit(model, x, y, self._top, a, fp, "table")
            if xy is not None:
                raise PlacementError(f"{name} at {xy} overlaps an object already placed or the arm")
        raise PlacementError(f"no free spot for {name} in region {region!r}")

    def _commit(self, model, x, y, z_support, yaw, fp, support) -> str:
        f = object_facts(model)
        z = z_support - f.bbox_lo[2] + self.params.scene.drop_height
        pl = Placement(model.name, (float(x), float(y), float(z)), yaw_quat(yaw), support)
        self._placed.append(_Placed(model, pl, fp, support))
        return model.name

    def _add_inside(self, model: ObjectModel, inside: tuple[str, str], yaw: float | None) -> str:
        fixture_name, region_name = inside
        host = next((p for p in self._placed if p.model.name == fixture_name), None)
        if host is None:
            raise KeyError(f"no fixture {fixture_name!r} placed yet")
        reg = host.model.region(region_name)
        f = object_facts(model)
        if reg.closed and f.dimensions[2] > reg.hi[2] - reg.lo[2]:
            raise PlacementError(
                f"{model.name} ({f.dimensions[2]:.3f} m tall) does not fit in {fixture_name}/{region_name}"
            )
        # Work in the fixture's frame; region bodies (door, drawer) are not rotated relative to it.
        body_off = body_transform(host.model, reg.body)[:3, 3]
        hyaw = 2 * np.arctan2(host.placement.quat[3], host.placement.quat[0])
        c, s = np.cos(hyaw), np.sin(hyaw)
        rot = np.array([[c, -s], [s, c]])
        host_xy = np.array(host.placement.pos[:2])
        support = f"{fixture_name}/{region_name}"
        gap = self.params.scene.placement_gap / 2
        for _ in range(self.params.scene.max_tries):
            a = float(self.rng.uniform(0, 2 * np.pi)) if yaw is None else yaw - hyaw
            lx = self.rng.uniform(reg.lo[0], reg.hi[0])
            ly = self.rng.uniform(reg.lo[1], reg.hi[1])
            fp_body = _footprint(model, lx, ly, a, gap)
            if not np.all((fp_body >= np.array(reg.lo[:2])) & (fp_body <= np.array(reg.hi[:2]))):
                continue
            fp_world = (fp_body + body_off[:2]) @ rot.T + host_xy
            if self._free(fp_world, support):
                xy = rot @ (np.array([lx, ly]) + body_off[:2]) + host_xy
                z = host.placement.pos[2] + body_off[2] + reg.lo[2]
                return self._commit(model, xy[0], xy[1], z, a + hyaw, fp_world, support)
        raise PlacementError(f"no free spot for {model.name} in {support}")

    def clutter(
        self, around: str, count: int | None = None, pool: tuple[str, ...] = DISTRACTORS
    ) -> list[str]:
        """Surrounds object ``around`` with ``count`` distractors (6-8 drawn from the seed by default)."""
        target = next((p for p in self._placed if p.model.name == around), None)
        if target is None:
            raise KeyError(f"no object {around!r} placed yet")
        self.target = around
        count = int(self.rng.integers(6, 9)) if count is None else count
        lo, hi = self.params.scene.clutter_ring
        t_r = _radius(target.model)
        tx, ty = target.placement.pos[:2]
        (x0, x1), (y0, y1) = self.params.region("table")
        names = []
        for _ in range(count):
            cat = str(self.rng.choice(pool))
            name = self._name(cat, None)
            model = self._make(cat, name)
            r = _radius(model)
            for _try in range(self.params.scene.max_tries):
                ang = self.rng.uniform(0, 2 * np.pi)
                dist = t_r + self.rng.uniform(lo, hi) + r * self.rng.uniform(0.5, 1.0)
                x, y = tx + dist * np.cos(ang), ty + dist * np.sin(ang)
                if not (x0 <= x <= x1 and y0 <= y <= y1):
                    continue
                a = float(self.rng.uniform(0, 2 * np.pi))
                fp = _footprint(model, x, y, a, self.params.scene.placement_gap / 2)
                if self._free(fp, "table") and not self._under_hand(model, x, y, self._top, a):
                    names.append(self._commit(model, x, y, self._top, a, fp, "table"))
                    break
            else:
                self._counts[cat] -= 1  # the name was not used
        return names

    def build(self) -> SceneLayout:
        return SceneLayout(
            seed=self.seed,
            models=tuple(p.model for p in self._placed),
            placements=tuple(p.placement for p in self._placed),
            target=self.target,
            table_top=self._top,
            told=tuple(self._told),
        )


def single_object_scene(category_name: str, *, seed: int = 0, xy=(0.0, 0.0), yaw: float = 0.0,
                        dims: dict[str, float] | None = None, variant: str = "") -> SceneLayout:
    """One object (or fixture) on the table at a given spot."""
    b = SceneBuilder(seed=seed)
    if category(category_name).fixture:
        b.add_fixture(category_name, xy=xy, yaw=yaw, dims=dims)
    else:
        b.add(category_name, xy=xy, yaw=yaw, dims=dims, variant=variant)
    return b.build()


def clutter_scene(target: str = "Mug", *, seed: int = 0, count: int | None = None) -> SceneLayout:
    """A target in the table's centre region with 6-8 distractors around it."""
    b = SceneBuilder(seed=seed)
    name = b.add(target, region="center")
    b.clutter(around=name, count=count)
    return b.build()
