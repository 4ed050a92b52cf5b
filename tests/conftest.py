import itertools
import os
import socket
import sys
import threading
from pathlib import Path

import pytest

# Offscreen rendering on the CPU, chosen before anything imports MuJoCo (a test file may import it first).
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
os.environ.setdefault("HF_HUB_OFFLINE", "1")  # no test may reach a model hub

ROOT = Path(__file__).resolve().parents[1]
AFFORDKB = [sys.executable, "-m", "affordkb.cli"]
_ids = itertools.count()


@pytest.fixture(scope="session")
def engine():
    from affordkb.kb.engine import shared_engine

    return shared_engine()


@pytest.fixture
def scene_id(request):
    """A scene id no other test uses (the engine is shared by the session)."""
    return f"t{next(_ids)}_{request.node.name[:40]}".replace("[", "_").replace("]", "_").replace("-", "_")


@pytest.fixture
def store(engine):
    from affordkb.kb.store import Store

    return Store(engine=engine)


@pytest.fixture
def cli_env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


@pytest.fixture
def listener():
    """A loopback port that accepts connections and never answers (a stalling context server); its peers."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)
    srv.settimeout(0.2)
    seen: list = []
    held: list = []
    stop = threading.Event()

    def accept():
        while not stop.is_set():
            try:
                conn, peer = srv.accept()
            except OSError:
                continue
            seen.append(peer)
            held.append(conn)  # never answered, never closed until the test ends

    t = threading.Thread(target=accept, daemon=True)
    t.start()
    yield f"127.0.0.1:{srv.getsockname()[1]}", seen
    stop.set()
    t.join(timeout=2)
    for c in held:
        c.close()
    srv.close()
