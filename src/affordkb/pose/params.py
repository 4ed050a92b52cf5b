"""The pose stage's settings (``params.json`` beside this module), typed and read strictly
(:mod:`affordkb.params_file`): a key unknown or missing is an error naming it and the file."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from affordkb.params_file import load
from affordkb.pose.track import TrackParams

PARAMS_FILE = Path(__file__).with_name("params.json")


@dataclass(frozen=True)
class AnchorParams:
    """How anchors are cut and kept (anchors.py); params.json's "_why" says what each is for."""

    grow: float
    new_view_deg: float
    cap: int
    min_points: int


@dataclass(frozen=True)
class EstimateParams:
    """The registration's settings (estimate.py)."""

    voxel_m: float
    coarse_voxel_m: float
    reference_points: int
    yaw_hypotheses: int
    yaw_hypotheses_upright: int
    keep: int
    coarse_distance_m: float
    fine_distance_m: float
    coarse_iterations: int
    fine_iterations: int
    inlier_m: float
    free_space_m: float
    min_points: int
    symmetry_step_deg: float
    min_fitness: float


@dataclass(frozen=True)
class SourceParams:
    """The tracker as a pose source (source.py)."""

    period_s: float
    look_again: int
    associate_within_m: float


@dataclass(frozen=True)
class PoseParams:
    """Everything in pose/params.json."""

    anchors: AnchorParams
    estimate: EstimateParams
    track: TrackParams
    source: SourceParams


def load_pose_params(path: Path | str = PARAMS_FILE) -> PoseParams:
    """Reads a pose parameters file (the packaged ``params.json`` by default)."""
    return load(PoseParams, path)


@lru_cache(maxsize=1)
def pose_params() -> PoseParams:
    """The packaged pose settings, read once."""
    return load_pose_params()
