"""What the routers share: the store, the engine, and the simulated scenes that plans need."""

from __future__ import annotations

import json
import os
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from affordkb.api.problems import Problem
from affordkb.api.settings import Settings
from affordkb.kb.engine import PrologEngine, shared_engine
from affordkb.kb.store import Store

SIMS_FILE = "affordkb-sim-scenes.json"


@dataclass
class SimScene:
    """A scene made from a built-in simulated scene: the pipeline holds its geometry (for plans)."""

    builtin: str
    seed: int
    pipeline: Any  # affordkb.pipeline.Pipeline (imported lazily: the sim extra is optional)
    lock: threading.Lock = field(default_factory=threading.Lock)  # one simulator, one caller at a time


class Service:
    """The store (in memory or on disk) mirrored into the one Prolog engine, and the scenes' simulators."""

    def __init__(self, settings: Settings, engine: PrologEngine | None = None) -> None:
        self.settings = settings
        self.limits = settings.limits
        self.engine = engine or shared_engine()
        self.store = Store(directory=settings.store, engine=self.engine)
        self.sims: dict[str, SimScene] = {}
        self._lock = threading.Lock()  # scene creation and deletion
        # Which scenes came from a built-in simulated scene (name, seed), kept beside the store so that a
        # restarted server can rebuild their simulators when a plan is asked for.
        self._sims_file = Path(settings.store) / SIMS_FILE if settings.store else None
        self.recorded: dict[str, dict[str, Any]] = {}
        if self._sims_file is not None and self._sims_file.is_file():
            known = set(self.store.scenes())
            self.recorded = {k: v for k, v in json.loads(self._sims_file.read_text()).items() if k in known}

    def record(self, scene: str, builtin: str | None = None, seed: int = 0) -> None:
        """Remember (or, with builtin None, forget) a scene's simulator, durably before the client hears of it."""
        if builtin is None:
            self.recorded.pop(scene, None)
        else:
            self.recorded[scene] = {"builtin": builtin, "seed": seed}
        if self._sims_file is None:
            return
        tmp = self._sims_file.with_suffix(".tmp")
        with open(tmp, "w") as f:
            json.dump(self.recorded, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self._sims_file)

    def require(self, scene: str) -> None:
        if not self.store.has_scene(scene):
            raise Problem(404, "scene-not-found", "No such scene",
                          f"there is no scene {scene!r}; POST /scenes makes one", scene=scene)

    def close(self) -> None:
        self.store.close()
