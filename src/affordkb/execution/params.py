"""The execution monitor's and the executive's settings (``params.json`` beside this module), typed.

Read strictly (:mod:`affordkb.params_file`): a key unknown or missing is an error naming it and the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from affordkb.params_file import load

PARAMS_FILE = Path(__file__).with_name("params.json")


@dataclass(frozen=True)
class MonitorParams:
    """Horizons and gains of the monitor (monitor.py) and of replanning (executive.py); params.json's "_why"
    says what each is for."""

    lookahead_s: float
    still_m: float
    safe_height: float
    retreat_speed: float
    retreat_pos_tolerance: float
    sweep_tolerance_m: float
    vertical_approach: float
    clearance_above: float
    max_height: float


@dataclass(frozen=True)
class ExecutionParams:
    """Everything in execution/params.json."""

    monitor: MonitorParams


def load_execution_params(path: Path | str = PARAMS_FILE) -> ExecutionParams:
    """Reads an execution parameters file (the packaged ``params.json`` by default)."""
    return load(ExecutionParams, path)


@lru_cache(maxsize=1)
def monitor_params() -> MonitorParams:
    """The packaged monitor settings, read once."""
    return load_execution_params().monitor
