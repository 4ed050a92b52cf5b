"""Simulation parameters kept as data (``params.json``), loaded into frozen dataclasses.

Contact settings, the simulator's side of the object variants, table regions, control gains, the skills'
speeds and tolerances and measurement thresholds live in one JSON file so that every results table can state
them and a run can override them without touching code. The materials objects are made of are the objects' own
data (:mod:`affordkb.objects.materials`). The file is read strictly (:mod:`affordkb.params_file`): a key
unknown or missing is an error naming it and the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from affordkb.params_file import load

PARAMS_FILE = Path(__file__).with_name("params.json")
ROBOT_BASE = np.array([-0.56, 0.0, 0.912])  # robosuite's Panda base in the table arena (world frame, m)


@dataclass(frozen=True)
class ContactParams:
    """Contact settings applied to every object geom."""

    condim: int
    priority: int
    torsional_friction: float
    rolling_friction: float
    solref: tuple[float, ...]
    solimp: tuple[float, ...]
    margin: float


@dataclass(frozen=True)
class TableParams:
    full_size: tuple[float, float, float]
    friction: tuple[float, float, float]
    offset: tuple[float, float, float]

    @property
    def top_z(self) -> float:
        return self.offset[2]


@dataclass(frozen=True)
class SceneParams:
    placement_gap: float
    drop_height: float
    max_tries: int
    clutter_ring: tuple[float, float]
    settle_steps: int
    randomize: dict[str, tuple[float, float]]  # factor ranges by property: "friction", "density"
    arm_keepout: dict[str, Any]  # "x" and "y" ranges, "above_z"


@dataclass(frozen=True)
class ControlParams:
    freq: int
    max_linear_speed: float
    max_angular_speed: float
    pos_tolerance: float
    rot_tolerance_deg: float
    settle_steps: int
    gripper_close_steps: int
    gripper_open_steps: int
    pregrasp_standoff: float
    lift_height: float
    retreat_distance: float
    place_clearance: float
    insert_standoff: float
    insert_height: float


@dataclass(frozen=True)
class SkillParams:
    """Speeds (fractions of the maximum speeds), tolerances (m, rad) and distances (m) of the Panda's skills;
    params.json's "skills" section says what each is for."""

    approach_speed: float
    approach_hold_factor: int
    approach_pos_tolerance: float
    held_min_width: float
    held_min_force: float
    reconfigure_tolerance_factor: float
    carry_speed: float
    carry_pos_tolerance: float
    carry_hold_steps: int
    place_above: float
    place_lower_speed: float
    set_down_speed: float
    set_down_pos_tolerance: float
    set_down_hold_steps: int
    insert_speeds: tuple[float, float, float]
    retreat_pos_tolerance: float
    free_spot_grid: int
    down_approach_z: float
    joint7_margin: float
    plan_arm_tilt_deg: float
    handle_grip_depth: float
    handle_pregrasp_standoff: float
    drag_speed: float
    hinge_settle_tolerance: float
    slide_settle_tolerance: float
    hinge_reached_tolerance: float
    slide_reached_tolerance: float
    fixture_retreat_height: float
    door_open_angle: float
    drawer_open_distance: float
    door_push_at: float
    door_pad_below_top: float
    finger_clear: float
    door_standoff: float
    door_above: float
    door_above_pos_tolerance: float
    door_reach_pos_tolerance: float
    door_push_past: float
    door_closed_fraction: float
    door_back_out: float
    door_rise: float


@dataclass(frozen=True)
class MeasureParams:
    displacement_threshold: float
    on_xy_distance: float
    in_margin: float
    identity_distance: float  # m in the table's plane: a perceived object further from each of its category is none


@dataclass(frozen=True)
class HoldingParams:
    """The least-holding-force probe (sim/holding.py); params.json's "holding" section says what each is for.
    Forces in N per finger, lengths in m."""

    low: float
    high: float
    tolerance: float
    lift: float
    carry: float
    jerk: float


@dataclass(frozen=True)
class DepthNoiseParams:
    """A Kinect-like depth sensor's noise (sim/depth_noise.py); params.json's "depth_noise" section says what
    each is for. Lengths in m, shifts in pixels; quantisation_inverse_step (m^-1) is None for no quantisation."""

    axial_a: float
    axial_b: float
    axial_c: float
    lateral_sigma_px: float
    edge_jump: float
    edge_drop_probability: float
    dropout_probability: float
    quantisation_inverse_step: float | None


@dataclass(frozen=True)
class SimParams:
    """All simulation parameters."""

    contact: ContactParams
    variants: dict[str, dict[str, Any]]  # what the simulator makes of "soft" and "deformable"
    table: TableParams
    scene: SceneParams
    control: ControlParams
    skills: SkillParams
    measure: MeasureParams
    holding: HoldingParams
    depth_noise: DepthNoiseParams
    regions: dict[str, tuple[tuple[float, float], tuple[float, float]]]

    def region(self, name: str) -> tuple[tuple[float, float], tuple[float, float]]:
        """A table region's (x range, y range) in the world frame."""
        try:
            return self.regions[name]
        except KeyError:
            raise KeyError(f"unknown table region {name!r}; known: {sorted(self.regions)}") from None


def load_params(path: Path | str = PARAMS_FILE) -> SimParams:
    """Reads a parameters file (the packaged ``params.json`` by default); ParamsError names a bad key."""
    return load(SimParams, path)


@lru_cache(maxsize=1)
def default_params() -> SimParams:
    """The packaged parameters, read once."""
    return load_params()
