"""Scenes from task specs: a :class:`~affordkb.sim.scene.SceneLayout` built from a spec's declarations and :init.

What :init says becomes a placement:

- ``(On x <table>_<region>)``: x stands on the table at a spot drawn from the region's ranges (and yaw
  from its ``:yaw_rotation``; an object with none gets a random yaw, a fixture faces the robot);
- ``(On x y)`` / ``(In x y)`` / ``(On|In x <y>_<region>)`` with y an object or fixture: x goes into y's
  region (its ``top`` region for On, its first for In, or the one named; LIBERO's region names map onto
  our models' through ``types.json``); On onto a y without regions stacks x on y's top;
- ``(Close f)``: nothing to do, fixtures start closed. ``(Open f)`` is refused: our layouts have no
  joint state, so a fixture cannot start open;
- objects :init does not place stand anywhere on the table; ``(:clutter (x lo hi))`` surrounds x with
  lo..hi distractors.

Coordinates: a region's ranges are read in the table's frame, the centre of its top with x away from the
robot and y to its left, as LIBERO's are (our table's top centre is the world origin in x and y). Our
table (0.8 x 1.2 m) is smaller than LIBERO's kitchen tables and the arm's comfortable reach smaller
still, so every range is clipped to the reachable region ``params.regions.table`` (x +-0.22, y +-0.35 m);
a range wholly outside it is an error naming both. Nothing is scaled: a spot inside our reach is where
the file says. Our suite's files are written in these coordinates.

Everything random (spots, yaws, sizes, per-object friction and density factors, the clutter) is drawn
from one generator seeded with ``seed``: the same spec and seed give the same layout.
"""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from affordkb.objects import category, make_object
from affordkb.objects.facts import object_facts
from affordkb.sim.params import SimParams, default_params
from affordkb.sim.scene import Placement, PlacementError, SceneBuilder, SceneLayout
from affordkb.tasks.bddl import Region, TaskSpec

TYPES_FILE = Path(__file__).with_name("types.json")
TABLE = "table"  # the sim's name of the table, as measure.py knows it
CLUTTER_ROUNDS = 5  # draws of the distractors that did not fit before giving up

# Where a region reference resolves to: (host sim name or "table", host's region name or None).
RegionRef = tuple[str, str | None]


class SceneError(ValueError):
    """A spec that cannot be laid out on our table (unknown type, region or a placement that cannot work)."""


@lru_cache(maxsize=1)
def _types() -> dict:
    return json.loads(TYPES_FILE.read_text(encoding="utf-8"))


def category_of(bddl_type: str) -> str:
    """Our category for a BDDL type (``akita_black_bowl`` -> ``Bowl``; tables -> ``Table``).

    Raises:
        SceneError: An unknown type; the message lists the known ones.
    """
    types = _types()["types"]
    try:
        return types[bddl_type]
    except KeyError:
        raise SceneError(f"unknown BDDL type {bddl_type!r}; known: {', '.join(sorted(types))}") from None


def region_of(cat: str, region: str, host: str) -> str:
    """The model region a BDDL region name on a ``cat`` object means (its own name or LIBERO's)."""
    model_regions = [r.name for r in make_object(cat).regions]
    if region in model_regions:
        return region
    alias = _types()["regions"].get(cat, {}).get(region)
    if alias is not None:
        return alias
    aliases = sorted(_types()["regions"].get(cat, {}))
    raise SceneError(f"{host} ({cat}) has no region {region!r}; its regions: {model_regions}"
                     + (f", or LIBERO's {aliases}" if aliases else ""))


def _snake(cat: str) -> str:
    return re.sub(r"(?<!^)(?=[A-Z])", "_", cat).lower()


def sim_names(cats: dict[str, str]) -> dict[str, str]:
    """A sim name for each BDDL object: its category's word and the name's index (``akita_black_bowl_1`` ->
    ``bowl_1``). Perception labels an object by its name, so the name says what we built, not what
    LIBERO's asset was. A name already of that form stays as it is; a taken one takes the next free index."""
    out: dict[str, str] = {}
    rest = []
    for n, c in cats.items():
        if c == "Table":
            continue
        if re.fullmatch(rf"{_snake(c)}_\d+", n):
            out[n] = n
        else:
            rest.append(n)
    taken = set(out.values())
    for n in rest:
        stem = _snake(cats[n])
        m = re.search(r"_(\d+)$", n)
        i = int(m.group(1)) if m else 1
        while f"{stem}_{i}" in taken:
            i += 1
        out[n] = f"{stem}_{i}"
        taken.add(out[n])
    return {n: out[n] for n in cats if n in out}


@dataclass(frozen=True)
class TaskScene:
    """A spec laid out for a seed.

    Attributes:
        layout: Models and initial poses (its ``target`` is :attr:`target`).
        names: BDDL name -> sim name for objects and fixtures (a table maps to ``"table"``), and region
            full name -> ``(host sim name or "table", host region name or None)``.
        target: Sim name of the first object of interest (what the task grasps first).
        spec: The spec it was built from.
        table_ranges: Full name of each table region -> its ranges clipped to our table, world x/y (m).
    """

    layout: SceneLayout
    names: dict[str, str | RegionRef]
    target: str
    spec: TaskSpec
    table_ranges: dict[str, tuple[tuple[float, float, float, float], ...]]

    def resolve(self, name: str) -> tuple[str, str | None, tuple[float, float] | None]:
        """Where a BDDL name puts things: ``(host, region, xy)``.

        An object or fixture gives ``(sim name, None, None)``; a region of an object or fixture
        ``(host, region, None)``; a table region ``("table", None, centre xy of its first range)``.
        """
        ref = self.names.get(name)
        if ref is None:
            raise KeyError(f"{name!r} is not an object, fixture or region of {self.spec.source}")
        if isinstance(ref, str):
            return ref, None, None
        host, region = ref
        if host == TABLE:
            x0, y0, x1, y1 = self.table_ranges[name][0]
            return TABLE, None, ((x0 + x1) / 2, (y0 + y1) / 2)
        return host, region, None


def _clip(region: Region, params: SimParams) -> tuple[tuple[float, float, float, float], ...]:
    (ax0, ax1), (ay0, ay1) = params.region("table")
    out = []
    for x0, y0, x1, y1 in region.ranges:
        c = (max(x0, ax0), max(y0, ay0), min(x1, ax1), min(y1, ay1))
        if c[0] > c[2] or c[1] > c[3]:
            raise SceneError(f"region {region.full_name} range {(x0, y0, x1, y1)} lies outside our table's reach "
                             f"x {ax0}..{ax1}, y {ay0}..{ay1} (m, table frame)")
        out.append(c)
    return tuple(out)


class _Layout:
    """One spec laid out with one builder (all draws from its generator, in the spec's order)."""

    def __init__(self, spec: TaskSpec, seed: int, params: SimParams, randomize: bool):
        self.spec = spec
        self.params = params
        self.b = SceneBuilder(seed=seed, params=params, randomize=randomize)
        self.rng = self.b.rng
        self.cats = {n: category_of(t) for n, t in {**spec.fixtures, **spec.objects}.items()}
        self.sim = sim_names(self.cats)
        self.names: dict[str, str | RegionRef] = {n: (TABLE if c == "Table" else self.sim[n])
                                                  for n, c in self.cats.items()}
        self.table_ranges: dict[str, tuple] = {}
        for full, reg in spec.regions.items():
            tcat = self.cats.get(reg.target)
            if tcat is None:
                continue  # a region on an undeclared target (LIBERO ships some); usable by nothing
            if tcat == "Table":
                if reg.ranges:
                    self.table_ranges[full] = _clip(reg, params)
                    self.names[full] = (TABLE, None)
            else:
                self.names[full] = (self.sim[reg.target], region_of(tcat, reg.name, reg.target))
        self.stacked: list[tuple[str, str, str]] = []  # (BDDL name, sim name, sim name of the host)

    def where(self) -> dict[str, tuple[str, str]]:
        """Each placed thing -> (predicate, where) from :init, refusing what cannot be laid out."""
        out: dict[str, tuple[str, str]] = {}
        for atom in self.spec.init:
            src = f"{self.spec.source}:{atom.line}"
            if atom.predicate == "close":
                continue
            if atom.predicate == "open":
                raise SceneError(f"{src}: {atom}: fixtures start closed in our scenes; a spec cannot open one at "
                                 "the start (the robot opens it)")
            if atom.predicate not in ("on", "in"):
                raise SceneError(f"{src}: {atom}: only On, In and Close can be laid out")
            obj, host = atom.args
            if obj not in self.cats or self.cats[obj] == "Table":
                raise SceneError(f"{src}: {atom}: {obj} is not an object or fixture that can be placed")
            if obj in out:
                raise SceneError(f"{src}: {atom}: {obj} is placed twice in :init")
            if host not in self.names:
                raise SceneError(f"{src}: {atom}: {host} is a region on an undeclared target")
            out[obj] = (atom.predicate, host)
        return out

    def build(self) -> TaskScene:
        where = self.where()
        # :init's order, then the objects it does not place; sorted (stably) into fixtures first, then what
        # stands in a table region, then what stands anywhere, then what goes on or in something placed before.
        order = list(where) + [n for n in self.cats if n not in where and self.cats[n] != "Table"]
        pending = sorted(order, key=lambda n: (not category(self.cats[n]).fixture, self._stage(where, n)))
        placed: set[str] = set()
        while pending:
            progress = False
            for n in list(pending):
                host = self._host(where, n)
                if host is not None and host not in placed:
                    continue
                self._place(n, where.get(n))
                placed.add(n)
                pending.remove(n)
                progress = True
            if not progress:
                raise SceneError(f"{self.spec.source}: :init places {', '.join(pending)} on each other in a cycle")
        for obj, (lo, hi) in self.spec.clutter.items():
            self._clutter(self.sim[obj], lo, hi)
        layout = self._stack(self.b.build())
        target = self._target()
        return TaskScene(dataclasses.replace(layout, target=target), self.names, target, self.spec,
                         self.table_ranges)

    def _clutter(self, obj: str, lo: int, hi: int) -> None:
        # The builder skips a distractor it finds no spot for: draw again for the missing ones, a few rounds.
        want = int(self.rng.integers(lo, hi + 1))
        placed: list[str] = []
        for _ in range(CLUTTER_ROUNDS):
            if len(placed) >= want:
                break
            placed += self.b.clutter(around=obj, count=want - len(placed))
        # Fewer than drawn is still a scene the spec allows as long as it has at least lo.
        if len(placed) < lo:
            raise SceneError(f"{self.spec.source}: only {len(placed)} of {want} distractors fit around {obj} "
                             f"(the spec asks for {lo} to {hi})")

    def _target(self) -> str:
        for n in self.spec.obj_of_interest:
            ref = self.names.get(n)
            if isinstance(ref, str) and ref != TABLE:
                return ref
        raise SceneError(f"{self.spec.source}: no object of interest names an object to grasp")

    def _stage(self, where, n: str) -> int:
        """0: in a table region, 1: anywhere on the table, 2: on or in another object."""
        w = where.get(n)
        if w is None or self.names[w[1]] == TABLE:
            return 1
        return 0 if self.names[w[1]] == (TABLE, None) else 2

    def _host(self, where, n: str) -> str | None:
        if self._stage(where, n) < 2:
            return None
        w = where[n]
        return self.spec.regions[w[1]].target if w[1] in self.spec.regions else w[1]

    def _place(self, bddl_name: str, how: tuple[str, str] | None) -> None:
        cat, name = self.cats[bddl_name], self.sim[bddl_name]
        variant = self.spec.variants.get(bddl_name, "")
        fixture = category(cat).fixture
        if how is None or self.names[how[1]] == TABLE:
            if fixture:
                raise SceneError(f"{self.spec.source}: fixture {bddl_name} needs a table region in :init to stand in")
            self.b.add(cat, name, region="table", variant=variant)
            return
        pred, where = how
        ref = self.names[where]
        if ref == (TABLE, None):
            self._on_table_region(name, cat, variant, fixture, self.spec.regions[where], self.table_ranges[where])
            return
        if fixture:
            raise SceneError(f"{self.spec.source}: fixture {bddl_name} can only stand on the table")
        host, region = (ref, None) if isinstance(ref, str) else ref
        host_model = self.b.build().model(host)
        if region is None:
            names = [r.name for r in host_model.regions]
            if not names:
                if pred == "in":
                    raise SceneError(f"{self.spec.source}: In({bddl_name}, {how[1]}): {how[1]} has no region to be in")
                self.stacked.append((bddl_name, name, host))  # stood on its top once everything else is placed
                return
            region = "top" if pred == "on" and "top" in names else names[0]
        try:
            self.b.add(cat, name, inside=(host, region), variant=variant)
        except PlacementError as e:
            raise SceneError(f"{self.spec.source}: {bddl_name} cannot be placed in {host}/{region}: {e}") from None

    def _on_table_region(self, name, cat, variant, fixture, region: Region, ranges) -> None:
        # What the task tells the robot: the region (all its ranges), not the spot drawn in it.
        told = ((min(r[0] for r in ranges), max(r[2] for r in ranges)),
                (min(r[1] for r in ranges), max(r[3] for r in ranges)))
        for _ in range(self.params.scene.max_tries):
            x0, y0, x1, y1 = ranges[int(self.rng.integers(len(ranges)))]
            xy = (float(self.rng.uniform(x0, x1)), float(self.rng.uniform(y0, y1)))
            if region.yaw_rotation is not None:
                yaw = float(self.rng.uniform(*region.yaw_rotation))
            else:
                yaw = 0.0 if fixture else float(self.rng.uniform(0, 2 * np.pi))
            try:
                if fixture:
                    self.b.add_fixture(cat, name, xy=xy, yaw=yaw, told=told)
                else:
                    self.b.add(cat, name, xy=xy, yaw=yaw, variant=variant, told=told)
                return
            except PlacementError:
                continue
        raise SceneError(f"{self.spec.source}: no free spot for {name} in {region.full_name} {ranges}")

    def _stack(self, layout: SceneLayout) -> SceneLayout:
        """Stands the objects put On a host without regions on its top (as builtin.stacked_scene does)."""
        for bddl, name, host in self.stacked:
            hp, hm = layout.placement(host), layout.model(host)
            scales = {}
            if self.b.randomize:  # the same per-object factors the builder draws for what it places
                r = self.params.scene.randomize
                scales = {"friction_scale": float(self.rng.uniform(*r["friction"])),
                          "density_scale": float(self.rng.uniform(*r["density"]))}
            model = make_object(self.cats[bddl], name, rng=self.rng, variant=self.spec.variants.get(bddl, ""),
                                **scales)
            top = hp.pos[2] + object_facts(hm).bbox_hi[2]
            pos = (hp.pos[0], hp.pos[1], top - object_facts(model).bbox_lo[2] + self.params.scene.drop_height)
            layout = dataclasses.replace(layout, models=layout.models + (model,),
                                         placements=layout.placements + (Placement(name, pos, hp.quat, host),))
            layout = layout.with_told_on(name, host, model.category)
        return layout


def layout_from_spec(spec: TaskSpec, seed: int, *, params: SimParams | None = None,
                     randomize: bool = True) -> TaskScene:
    """Lays a spec out on our table for one seed.

    Args:
        spec: The task.
        seed: Draws every spot, yaw, size and (with ``randomize``) friction and density factor.
        params: Simulation parameters (default: the packaged ones).
        randomize: Per-object friction and density factors (``params.scene.randomize``), so that trials
            differ in physics as well as in poses.

    Raises:
        SceneError: An unknown type or region, a region outside our table, a placement that cannot work.
    """
    return _Layout(spec, seed, params or default_params(), randomize).build()
