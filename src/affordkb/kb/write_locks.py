"""Locks that serialise the writes to one scene: among the threads of a process, and among the processes of a
machine that share a store.

Why a file lock and not only a condition in the store: `oxigraph serve` (0.5) runs each update on a snapshot taken
when it starts and commits it without checking what other updates committed meanwhile ("repeatable read"), so two
updates that both read version n of a scene and both write n+1 can both succeed. A conditional update catches a
writer that committed before ours started, not one that runs at the same moment; the kernel's flock does, and
releases the lock of a process that dies (kill -9) with it.
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from affordkb.kb.errors import KBError


class KeyedLocks:
    """One threading lock per key, kept only while someone holds or waits for it (keys come from clients)."""

    def __init__(self) -> None:
        self._guard = threading.Lock()
        self._locks: dict[str, tuple[threading.Lock, int]] = {}  # key -> (lock, holders and waiters)

    @contextmanager
    def __call__(self, key: str) -> Iterator[None]:
        with self._guard:
            lock, users = self._locks.get(key, (threading.Lock(), 0))
            self._locks[key] = (lock, users + 1)
        try:
            with lock:
                yield
        finally:
            with self._guard:
                users = self._locks[key][1] - 1
                if users:
                    self._locks[key] = (lock, users)
                else:
                    del self._locks[key]


def default_lock_dir(store_url: str) -> Path:
    """The lock folder of every process of this user on this machine that writes to the store at `store_url`."""
    digest = hashlib.sha256(store_url.encode("utf-8")).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / f"affordkb-write-locks-{os.getuid()}" / digest


class FileLocks:
    """Exclusive locks by key across processes: flock on one of `stripes` files in `directory`.

    Keys share a file when their hashes meet (a bounded number of files for ids that clients choose); two
    scenes that share one wait for each other's writes, nothing worse. A thread holds its own descriptor, so the
    threads of one process exclude each other too.
    """

    def __init__(self, directory: str | Path, stripes: int = 256) -> None:
        self.directory = Path(directory)
        self.stripes = stripes
        self.directory.mkdir(parents=True, exist_ok=True, mode=0o700)
        for d in (self.directory, self.directory.parent):
            st = d.stat()  # a folder another user made in /tmp could hold our locks: refuse it
            if st.st_uid != os.getuid():
                raise KBError(f"the write-lock folder {d} belongs to another user (uid {st.st_uid}): remove it, or "
                              "run as its owner")

    def path(self, key: str) -> Path:
        stripe = int.from_bytes(hashlib.sha256(key.encode("utf-8")).digest()[:4], "big") % self.stripes
        return self.directory / f"{stripe:04d}.lock"

    @contextmanager
    def __call__(self, key: str) -> Iterator[None]:
        fd = os.open(self.path(key), os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)  # releases the lock
