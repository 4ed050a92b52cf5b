"""What the routers share: the store, the engine, and the simulated scenes that plans need."""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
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
    """A scene made from a built-in simulated scene: the pipeline holds its geometry (for plans).

    Its simulator and offscreen renderer live on one thread of their own: an EGL context is current on the
    thread that made it, and the web server's worker threads change from request to request.
    """

    builtin: str
    seed: int
    thread: ThreadPoolExecutor = field(default_factory=lambda: ThreadPoolExecutor(1, thread_name_prefix="sim"))
    pipeline: Any = None  # affordkb.pipeline.Pipeline (imported lazily: the sim extra is optional)

    def run(self, fn: Callable[..., Any], *args: Any) -> Any:
        """fn(*args) on the scene's thread, one call at a time; its exception is raised here."""
        return self.thread.submit(fn, *args).result()

    def close(self) -> None:
        close = getattr(self.pipeline.env, "close", None) if self.pipeline is not None else None
        if close is not None:
            self.run(close)
        self.thread.shutdown(wait=False)


class Service:
    """The store (in memory or on disk) mirrored into the one Prolog engine, and the scenes' simulators."""

    def __init__(self, settings: Settings, engine: PrologEngine | None = None) -> None:
        self.settings = settings
        self.limits = settings.limits
        self.engine = engine or shared_engine()
        self.store = Store(directory=settings.store, engine=self.engine)
        self.sims: dict[str, SimScene] = {}
        # The scene ids, kept here as well: this service is the store's only writer, and the check for a scene
        # must not wait for the store's lock on the event loop while a large write commits.
        self.ids: set[str] = set(self.store.scenes())
        self.lock = threading.Lock()  # scene creation and deletion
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
        if scene not in self.ids:
            raise Problem(404, "scene-not-found", "No such scene",
                          f"there is no scene {scene!r}; POST /scenes makes one", scene=scene)

    def close(self) -> None:
        for sim in self.sims.values():
            sim.close()
        self.store.close()
