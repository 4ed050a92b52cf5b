"""Simulation parameters kept as data (``params.json``), loaded into dataclasses.

Contact settings, the simulator's side of the object variants, table regions, control gains and measurement
thresholds live in one JSON file so that every results table can state them and a run can override them
without touching code. The materials objects are made of are the objects' own data
(:mod:`affordkb.objects.materials`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

PARAMS_FILE = Path(__file__).with_name("params.json")
ROBOT_BASE = np.array([-0.56, 0.0, 0.912])  # robosuite's Panda base in the table arena (world frame, m)


@dataclass(frozen=True)
class ContactParams:
    """Contact settings applied to every object geom."""

    condim: int = 4
    priority: int = 1
    torsional_friction: float = 0.005
    rolling_friction: float = 0.0001
    solref: tuple[float, ...] = (0.02, 1.0)
    solimp: tuple[float, ...] = (0.9, 0.95, 0.001, 0.5, 2.0)
    margin: float = 0.0


@dataclass(frozen=True)
class TableParams:
    full_size: tuple[float, float, float] = (0.8, 1.2, 0.05)
    friction: tuple[float, float, float] = (1.0, 0.005, 0.0001)
    offset: tuple[float, float, float] = (0.0, 0.0, 0.8)

    @property
    def top_z(self) -> float:
        return self.offset[2]


@dataclass(frozen=True)
class SceneParams:
    placement_gap: float = 0.015
    drop_height: float = 0.002
    max_tries: int = 200
    clutter_ring: tuple[float, float] = (0.015, 0.09)
    settle_steps: int = 30
    randomize: dict = field(default_factory=lambda: {"friction": (0.8, 1.2), "density": (0.85, 1.15)})
    arm_keepout: dict = field(default_factory=lambda: {"x": (-0.16, -0.07), "y": (-0.11, 0.11), "above_z": 0.96})


@dataclass(frozen=True)
class ControlParams:
    freq: int = 20
    max_linear_speed: float = 0.25
    max_angular_speed: float = 1.5
    pos_tolerance: float = 0.006
    rot_tolerance_deg: float = 4.0
    settle_steps: int = 30
    gripper_close_steps: int = 14
    gripper_open_steps: int = 10
    pregrasp_standoff: float = 0.10
    lift_height: float = 0.30
    retreat_distance: float = 0.10
    place_clearance: float = 0.01
    insert_standoff: float = 0.08
    insert_height: float = 0.02


@dataclass(frozen=True)
class MeasureParams:
    displacement_threshold: float = 0.01
    on_xy_distance: float = 0.03
    in_margin: float = 0.005


@dataclass(frozen=True)
class SimParams:
    """All simulation parameters."""

    contact: ContactParams = field(default_factory=ContactParams)
    variants: dict[str, dict[str, float]] = field(default_factory=dict)
    table: TableParams = field(default_factory=TableParams)
    scene: SceneParams = field(default_factory=SceneParams)
    control: ControlParams = field(default_factory=ControlParams)
    measure: MeasureParams = field(default_factory=MeasureParams)
    regions: dict[str, tuple[tuple[float, float], tuple[float, float]]] = field(default_factory=dict)

    def region(self, name: str) -> tuple[tuple[float, float], tuple[float, float]]:
        """A table region's (x range, y range) in the world frame."""
        try:
            return self.regions[name]
        except KeyError:
            raise KeyError(f"unknown table region {name!r}; known: {sorted(self.regions)}") from None


def _tuples(d: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items() if not k.startswith("_")}


def load_params(path: Path | str = PARAMS_FILE) -> SimParams:
    """Reads a parameters file (the packaged ``params.json`` by default)."""
    raw = json.loads(Path(path).read_text())
    return SimParams(
        contact=ContactParams(**_tuples(raw.get("contact", {}))),
        variants={n: v for n, v in raw.get("variants", {}).items() if not n.startswith("_")},
        table=TableParams(**_tuples(raw.get("table", {}))),
        scene=SceneParams(**_tuples(raw.get("scene", {}))),  # arm_keepout stays a dict
        control=ControlParams(**_tuples(raw.get("control", {}))),
        measure=MeasureParams(**_tuples(raw.get("measure", {}))),
        regions={
            n: (tuple(r[0]), tuple(r[1])) for n, r in raw.get("regions", {}).items() if not n.startswith("_")
        },
    )


@lru_cache(maxsize=1)
def default_params() -> SimParams:
    """The packaged parameters, read once."""
    return load_params()
