"""How a task trial is judged and how hard it tries (``params.json`` beside this module), typed.

Read strictly (:mod:`affordkb.params_file`): a key unknown or missing is an error naming it and the file.
The settings of the disturbances a run may add are typed by the disturbance registry
(:mod:`affordkb.execution.disturbances`), one entry per registered name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

from affordkb.execution.disturbances import disturbance_settings
from affordkb.params_file import load

PARAMS_FILE = Path(__file__).with_name("params.json")


@dataclass(frozen=True)
class TrialParams:
    """Everything in tasks/params.json; its "_why" entries say what each is for."""

    stable_slip_mm: float
    stable_slip_deg: float
    attempts: int
    disturb: dict[str, Any]  # each registered disturbance's settings, by its name
    cameras: tuple[str, ...]
    drawer_open_fraction: float
    door_open_angle: float


def load_trial_params(path: Path | str = PARAMS_FILE) -> TrialParams:
    """Reads a trial parameters file (the packaged ``params.json`` by default)."""
    p = load(TrialParams, path)
    return dataclasses.replace(p, disturb=disturbance_settings(p.disturb, path, "disturb"))


@lru_cache(maxsize=1)
def trial_params() -> TrialParams:
    """The packaged trial parameters, read once."""
    return load_trial_params()
