"""What the routers share: the store, the engine, and the scenes that plans need: simulated ones (and how they
are simulated, or simulated again after a restart) and ones made from camera frames (api.frame_scenes)."""

from __future__ import annotations

import json
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from affordkb.api.frame_scenes import FrameScenes
from affordkb.api.problems import Problem
from affordkb.api.settings import Settings
from affordkb.kb.engine import PrologEngine, shared_engine
from affordkb.kb.remote_store import RemoteStore
from affordkb.kb.store import Store
from affordkb.kb.write_locks import KeyedLocks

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


def missing(scene: str) -> Problem:
    """The 404 of a scene the server does not hold."""
    return Problem(404, "scene-not-found", "No such scene", f"there is no scene {scene!r}; POST /scenes makes one",
                   scene=scene)


class Service:
    """The store (in memory, on disk, or shared with other processes) mirrored into this process's Prolog engine,
    the scenes' simulators, and the perception of the scenes made from camera frames.

    With a shared store (settings.store_url) other processes write scenes too: whether a scene exists is asked of
    the store, which brings this process's mirror of it up to date on the way (Service.exists). Simulated and
    frame scenes keep their geometry in the process that made them, so a shared store has RDF scenes only.
    """

    def __init__(self, settings: Settings, engine: PrologEngine | None = None) -> None:
        self.settings = settings
        self.limits = settings.limits
        self.engine = engine or shared_engine()
        self.engine.start_readers(settings.query_threads)  # sandboxed goals side by side (the first count stays)
        self.shared = settings.store_url is not None
        if self.shared:
            self.store: Store = RemoteStore(settings.store_url, engine=self.engine)
        else:
            self.store = Store(directory=settings.store, engine=self.engine)
        self.sims: dict[str, SimScene] = {}
        self.frames = FrameScenes(self.store, self.engine, self.limits, settings.store)
        self.frames.recover()  # before the ids are read: a frame write a crash interrupted is finished or undone
        # The scene ids, kept here as well: this service is the store's only writer, and the check for a scene
        # must not wait for the store's lock on the event loop while a large write commits. (Not with a shared
        # store, whose other writers this set would not see.)
        self.ids: set[str] = set() if self.shared else set(self.store.scenes())
        self.lock = threading.Lock()  # scene creation and deletion
        # Every write to one scene (create, patch, delete) holds its lock from the check that it exists (or
        # not) to the commit: a PATCH cannot land after a DELETE and bring the scene back.
        self.scene_lock = KeyedLocks()  # one lock per scene id, kept only while held or awaited
        # Which scenes came from a built-in simulated scene (name, seed), kept beside the store so that a
        # restarted server can rebuild their simulators when a plan is asked for.
        self._sims_file = Path(settings.store) / SIMS_FILE if settings.store else None
        self.recorded: dict[str, dict[str, Any]] = {}
        self._pending: dict[str, dict[str, Any]] = {}  # built-in scenes being simulated, not yet acknowledged
        if self._sims_file is not None and self._sims_file.is_file():
            self._recover(json.loads(self._sims_file.read_text()))

    def _recover(self, on_file: dict[str, dict[str, Any]]) -> None:
        """Undo what a crash left half done: a built-in scene still pending was never acknowledged (whole or
        not at all), and an entry whose scene is gone (killed between the drop and the forgetting) must go
        before a new scene of that id takes it for its own."""
        for scene, entry in on_file.items():
            if entry.get("pending") and scene in self.ids:
                self.store.drop(scene)
                self.ids.discard(scene)
        self.recorded = {k: v for k, v in on_file.items() if k in self.ids and not v.get("pending")}
        if self.recorded != on_file:
            self._save()

    def record(self, scene: str, builtin: str | None = None, seed: int = 0, pending: bool = False) -> None:
        """Remember (or, with builtin None, forget) a scene's simulator, durably before the client hears of it.

        pending: the scene is about to be built; recorded before the store holds any of it, so that a restart
        can tell a scene the server died building (it is dropped) from one it acknowledged.
        """
        self.recorded.pop(scene, None)
        self._pending.pop(scene, None)
        if builtin is not None:
            (self._pending if pending else self.recorded)[scene] = {"builtin": builtin, "seed": seed}
        self._save()

    def _save(self) -> None:
        if self._sims_file is None:
            return
        tmp = self._sims_file.with_suffix(".tmp")
        with open(tmp, "w") as f:
            json.dump({**self.recorded, **{k: {**v, "pending": True} for k, v in self._pending.items()}}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self._sims_file)

    def exists(self, scene: str) -> bool:
        """Whether the server holds the scene. With a shared store this asks the store (blocking: call it off the
        event loop) and brings this process's mirror of the scene up to its version, so that what follows sees
        every write acknowledged before, by any process."""
        return self.store.refresh(scene) if self.shared else scene in self.ids

    def scene_ids(self) -> list[str]:
        """The ids of the scenes the server holds, sorted (with a shared store, every process's)."""
        return self.store.scenes() if self.shared else sorted(self.ids)

    def require(self, scene: str) -> None:
        """404 unless the server holds the scene (with a shared store: its mirror then up to date, see exists)."""
        if not self.exists(scene):
            raise missing(scene)

    def refuse_shared(self, part: str, what: str) -> None:
        """501 with a shared store, for scenes whose geometry would live in one process only."""
        if self.shared:
            raise Problem(501, "not-shared", "Not available with a shared store",
                          f"{part}: {what} keep their geometry in the one server process that made them, and this "
                          "server shares its scenes among processes (--store-url); send RDF scenes here, or use a "
                          "single-process server (--store DIR) for them", part=part)

    def simulated(self, scene: str) -> bool:
        """Whether the scene was made from a built-in simulated scene (or is being made from one)."""
        return scene in self.sims or scene in self.recorded or scene in self._pending

    def plannable(self, scene: str) -> bool:
        """Whether the scene has the geometry a plan needs: simulated, or perceived from a camera frame."""
        return scene in self.sims or scene in self.recorded or scene in self.frames

    def require_plannable(self, scene: str) -> None:
        """404 as require(), then 409 unless the scene has geometry: made from a built-in simulated scene, or
        from camera frames."""
        self.require(scene)
        self.require_geometry(scene)

    def require_geometry(self, scene: str) -> None:
        """409 unless the scene (one the server holds) has geometry: see require_plannable."""
        if not self.plannable(scene):
            raise Problem(409, "geometry-needed", "The scene has no geometry",
                          f"scene {scene!r} holds RDF only; planning needs the objects' shapes. Send it a camera "
                          "frame (POST /scenes/{id}/frames, an RGB-D .npz), or create the scene from a built-in "
                          'simulated scene (POST /scenes {"builtin": "clutter", "seed": 0}) to plan in it.',
                          scene=scene)

    @contextmanager
    def locked(self, scene: str) -> Iterator[None]:
        """Hold the scene's lock, the scene still there (404 otherwise): a DELETE is wholly before or after.

        With a shared store the lock is this process's only, and the store checks again under its write lock,
        which every process takes (a PATCH commits with must_exist; a DELETE of a scene gone meanwhile is done).
        """
        with self.scene_lock(scene):
            if not self.shared:
                self.require(scene)
            yield

    def simulator(self, scene: str) -> SimScene:
        """The scene's simulator (404, 409 as require_plannable()); simulated again if it was made before a
        restart. Call it holding the scene's lock."""
        self.require_plannable(scene)
        sim = self.sims.get(scene)
        if sim is None:
            recorded = self.recorded[scene]
            sim = self.sims[scene] = self.build_sim(scene, recorded["builtin"], recorded["seed"])
        return sim

    def simulate(self, scene: str, builtin: str, seed: int) -> None:
        """Make a new scene from a built-in simulated scene, recorded durably. Call it holding the scene's lock.

        Recorded pending on disk before the store holds any of it: a restart drops a scene the server died building.
        """
        self.record(scene, builtin, seed, pending=True)
        try:
            self.sims[scene] = self.build_sim(scene, builtin, seed)
        except BaseException:
            self.record(scene, None)
            raise
        self.record(scene, builtin, seed)

    def build_sim(self, scene: str, builtin: str, seed: int) -> SimScene:
        """Simulate and perceive a built-in scene into the scene's graph (also to rebuild one after a restart)."""
        try:
            from affordkb.pipeline import Pipeline
            from affordkb.sim.builtin import SCENES, builtin_scene
        except ImportError as e:
            raise Problem(501, "no-simulator", "No simulator", f"builtin: this server has no simulator installed "
                          f"({e}); install affordkb[sim,perception]", part="builtin") from None
        if builtin not in SCENES:
            raise Problem(422, "unknown-builtin", "Unknown built-in scene",
                          f"builtin: no built-in scene {builtin!r}; scenes: {', '.join(SCENES)}", part="builtin")
        layout, target = builtin_scene(builtin, seed=seed)
        sim = SimScene(builtin, seed)

        def simulate():
            p = Pipeline(scene, seed=seed, engine=self.engine, store=self.store, layout=layout, target=target)
            p.reset()
            p.perceive()
            return p

        fresh = not self.store.has_scene(scene)
        self.store.create(scene)
        try:
            sim.pipeline = sim.run(simulate)
        except Exception:
            if fresh:
                self.store.drop(scene)  # a new scene is there whole or not at all
            sim.close()
            raise
        return sim

    def close(self) -> None:
        for sim in self.sims.values():
            sim.close()
        self.store.close()
