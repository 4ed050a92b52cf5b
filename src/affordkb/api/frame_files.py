"""The last frame of each frame scene, kept on disk beside the store so that a restarted server can plan again.

A frame scene's graph is in the store, but a plan needs what perception measured (the observed points, the fitted
table), which the store does not hold: a restarted server perceives the scene's last frame again. Each scene has a
folder of its own, ``<store>/affordkb-frames/<id>/``:

- ``frame.npz``: the last acknowledged frame, the bytes the client sent (read again with the same checks).
- ``next.npz``: the frame being perceived, written before the store is touched.
- ``undo.nt``: the scene's triples before that write (N-Triples; ``# absent`` when the scene did not exist).

A write goes: undo.nt, next.npz (each durable: temp file, fsync, rename, fsync the folder), the store's commit,
then removing undo.nt (the commit point), then renaming next.npz to frame.npz, then the answer. After a crash,
:meth:`FrameFiles.recover` finishes or undoes what was in flight: with undo.nt still there the store gets its
old triples back and next.npz goes; without it next.npz becomes frame.npz. A folder whose scene the store does
not hold (a crash between a DELETE's drop and the folder's removal) goes too.
"""

from __future__ import annotations

import logging
import os
import shutil
from pathlib import Path

from affordkb.kb.store import Store, parse_rdf

FRAMES_DIR = "affordkb-frames"
ABSENT = "# absent\n"
log = logging.getLogger("affordkb.api")


def fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def write_durably(path: Path, data: bytes) -> None:
    """Write `data` to `path` whole or not at all, on disk when this returns."""
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    fsync_dir(path.parent)


class FrameFiles:
    """The frame files of every frame scene of one on-disk store."""

    def __init__(self, store_dir: str | Path) -> None:
        self.root = Path(store_dir) / FRAMES_DIR
        self.root.mkdir(parents=True, exist_ok=True)

    def folder(self, scene: str) -> Path:
        return self.root / scene  # scene ids match models.SCENE_ID: no separators, no leading dot

    def scenes(self) -> set[str]:
        """The scenes that have an acknowledged frame."""
        return {d.name for d in self.root.iterdir() if (d / "frame.npz").is_file()}

    def frame(self, scene: str) -> bytes | None:
        path = self.folder(scene) / "frame.npz"
        return path.read_bytes() if path.is_file() else None

    def begin(self, scene: str, raw: bytes, store: Store) -> None:
        """Before the store is written: what to undo (the scene's triples now) and the new frame, both durable."""
        d = self.folder(scene)
        if not d.is_dir():
            d.mkdir()
            fsync_dir(self.root)
        undo = store.export(scene, "nt") if store.has_scene(scene) else ABSENT
        write_durably(d / "undo.nt", undo.encode())
        write_durably(d / "next.npz", raw)

    def commit(self, scene: str) -> None:
        """After the store's commit: the new frame is the scene's (durable when this returns)."""
        d = self.folder(scene)
        (d / "undo.nt").unlink()
        fsync_dir(d)  # the commit point: from here a restart keeps the new frame
        os.replace(d / "next.npz", d / "frame.npz")
        fsync_dir(d)

    def abort(self, scene: str) -> None:
        """The write failed before the store changed: forget the new frame (and the folder, if it holds no other)."""
        d = self.folder(scene)
        for name in ("next.npz", "next.npz.tmp", "undo.nt", "undo.nt.tmp"):
            (d / name).unlink(missing_ok=True)
        if d.is_dir() and not any(d.iterdir()):
            d.rmdir()
            fsync_dir(self.root)
        elif d.is_dir():
            fsync_dir(d)

    def delete(self, scene: str) -> None:
        """Forget a scene's frames (after its triples are dropped)."""
        d = self.folder(scene)
        if d.is_dir():
            shutil.rmtree(d)
            fsync_dir(self.root)

    def rollback(self, scene: str, store: Store) -> None:
        """Undo the write begun for `scene`: the store gets its old triples back, the new frame goes."""
        d = self.folder(scene)
        undo = d / "undo.nt"
        if undo.is_file():
            text = undo.read_text()
            if text == ABSENT:
                store.drop(scene)
            else:
                store.replace(scene, parse_rdf(data=text, format="nt"), source=f"undo of a frame of {scene}")
        self.abort(scene)

    def recover(self, store: Store) -> None:
        """Finish or undo the frame writes a crash interrupted (see the module's docstring); call it at start-up,
        before anything reads the store."""
        for d in sorted(p for p in self.root.iterdir() if p.is_dir()):
            scene = d.name
            for tmp in d.glob("*.tmp"):
                tmp.unlink()
            if (d / "undo.nt").is_file():
                self.rollback(scene, store)
                log.warning("scene %s: the frame being perceived when the server stopped was undone", scene)
            elif (d / "next.npz").is_file():
                os.replace(d / "next.npz", d / "frame.npz")
                fsync_dir(d)
            if d.is_dir() and (not store.has_scene(scene) or not (d / "frame.npz").is_file()):
                self.delete(scene)
