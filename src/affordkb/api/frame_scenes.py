"""Scenes made from camera frames (POST /scenes/{id}/frames): the real robot's path, with no simulator.

Each frame scene has a PerceivedScene (perception and the planner on what was seen) in memory; with an on-disk
store its last frame is kept beside the store (api.frame_files), and a restarted server perceives that frame again
when the scene is first planned in. Call every method holding the scene's lock (Service.scene_lock).
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from affordkb.api.frame_files import FrameFiles
from affordkb.api.frames import read_frame
from affordkb.api.problems import Problem
from affordkb.api.settings import Limits
from affordkb.kb.engine import PrologEngine
from affordkb.kb.store import Store, knowledge_graph
from affordkb.perception.frame import RGBDFrame

if TYPE_CHECKING:  # imported when first used: perception and planning need the sim extra (fcl, trimesh, scipy)
    from affordkb.perceived_scene import PerceivedScene
    from affordkb.perception.detectors.base import Detector
    from affordkb.perception.scene_graph import SceneGraph, SceneGraphBuilder

log = logging.getLogger("affordkb.api")
OPEN_VOCABULARY = "owlv2"  # the detector for frames without segmentation (weights on disk only)


class FrameScenes:
    """The frame scenes of one service: their perception in memory, their last frames on disk."""

    def __init__(self, store: Store, engine: PrologEngine, limits: Limits, store_dir: str | Path | None = None) -> None:
        self.store, self.engine, self.limits = store, engine, limits
        self.files = FrameFiles(store_dir) if store_dir else None
        self.perceived: dict[str, PerceivedScene] = {}
        self.ids: set[str] = set()  # every frame scene, perceived in memory or only on disk (after a restart)
        self._builder: SceneGraphBuilder | None = None
        self._open_vocabulary: Detector | None = None
        self._guard = threading.Lock()  # making the builder
        self._perception = threading.Lock()  # the builder is shared: one frame at a time goes through it

    def __contains__(self, scene: str) -> bool:
        return scene in self.ids

    def recover(self) -> None:
        """At start-up, before the store is read: finish or undo frame writes a crash interrupted."""
        if self.files is not None:
            self.files.recover(self.store)
            self.ids = self.files.scenes()

    def builder(self) -> SceneGraphBuilder:
        """The scene-graph builder all frame scenes share (its models take seconds to load), made once."""
        with self._guard:
            if self._builder is None:
                try:
                    from affordkb.perception.scene_graph import SceneGraphBuilder
                except ImportError as e:
                    raise _no_perception(e) from None
                self._builder = SceneGraphBuilder(knowledge_graph(), detector="sim")
            return self._builder

    def _new(self, scene: str) -> PerceivedScene:
        try:
            from affordkb.perceived_scene import PerceivedScene
        except ImportError as e:
            raise _no_perception(e) from None
        return PerceivedScene(scene, self.engine, self.store, self.builder())

    def detector(self, frame: RGBDFrame) -> Detector | None:
        """The detector for a frame: None (the builder's, which reads the frame's segmentation) when it has one,
        else the open-vocabulary detector; 422 when the frame has no segmentation and the server no such detector."""
        if frame.instance_ids is not None:
            return None
        if self._open_vocabulary is None:
            from affordkb.perception.detectors.base import BackendUnavailable, make_detector

            try:
                self._open_vocabulary = make_detector(OPEN_VOCABULARY, fallback=None)
            except (BackendUnavailable, ImportError, OSError) as e:
                raise Problem(422, "no-segmentation", "Frame without segmentation",
                              "instance_ids: the frame has no segmentation (instance_ids with instance_names), and "
                              f"this server cannot find objects without it: the {OPEN_VOCABULARY} detector is "
                              f"unavailable ({e}). Send a frame with segmentation, or give the server OWLv2 and SAM "
                              "weights on disk (AFFORDKB_OWLV2, AFFORDKB_SAM).", part="instance_ids") from None
        if frame.rgb is None:
            raise Problem(422, "invalid-frame", "Invalid frame", "rgb: a frame without segmentation needs rgb for "
                          f"the {OPEN_VOCABULARY} detector to find objects in", part="rgb")
        return self._open_vocabulary

    def perceive(self, scene: str, frame: RGBDFrame, raw: bytes) -> PerceivedScene:
        """Perceive a frame into the scene (created when absent), one validated write; with an on-disk store the
        frame (`raw`, its bytes) is durable before this returns. On any error the store and the files are as
        they were. Raises Problem, FrameError (perception's), KBError (the write's)."""
        detector = self.detector(frame)
        fresh = not self.store.has_scene(scene)
        if self.files is not None:
            self.files.begin(scene, raw, self.store)
        try:
            p = self._new(scene)
            with self._perception:
                p.perceive_frame(frame, detector=detector)  # one validated transaction, or nothing
            if fresh and not self.store.has_scene(scene):
                self.store.create(scene)  # a frame that shows nothing still makes the scene
        except BaseException:
            if self.files is not None:
                self.files.abort(scene)
            raise
        if self.files is not None:
            try:
                self.files.commit(scene)
            except BaseException:
                self.files.rollback(scene, self.store)
                raise
        self.perceived[scene] = p
        self.ids.add(scene)
        return p

    def scene(self, scene: str) -> PerceivedScene:
        """The scene's perception; after a restart, its last frame perceived again (read with the same checks)."""
        p = self.perceived.get(scene)
        if p is not None:
            return p
        raw = self.files.frame(scene) if self.files is not None else None
        if raw is None:
            raise LookupError(f"scene {scene!r} has no frame on file")
        frame = read_frame(raw, self.limits)
        p = self._new(scene)
        self.look(p, frame)
        self.perceived[scene] = p
        return p

    def look(self, p: PerceivedScene, frame: RGBDFrame, target: str | None = None) -> SceneGraph:
        """Perceive `frame` again into the scene (e.g. with the risk edges from `target`, the object to grasp)."""
        detector = self.detector(frame)
        with self._perception:
            return p.perceive_frame(frame, target=target, detector=detector)

    def drop(self, scene: str) -> None:
        """Forget a scene's frames (after its triples are dropped from the store)."""
        self.perceived.pop(scene, None)
        self.ids.discard(scene)
        if self.files is not None:
            self.files.delete(scene)


def _no_perception(e: ImportError) -> Problem:
    return Problem(501, "no-perception", "No perception", f"this server cannot perceive frames: {e}; install "
                   "affordkb[sim] (perception and the grasp planner need fcl, trimesh and scipy)")
