"""A real `affordkb serve` on a loopback port, as a child process (what a robot or tool talks to)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[2]
STARTUP_S = 90  # SWI-Prolog, the rules and the knowledge graphs load first
TOKEN = "test-token-0123"
KITCHEN = (ROOT / "examples" / "kitchen.ttl").read_text()
AKB = "https://w3id.org/affordkb#"
PROBLEM = "application/problem+json"


def kill9(proc: subprocess.Popen | None) -> None:
    """SIGKILL a child server and reap it (what a crash does)."""
    assert proc is not None
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)


def stop(proc: subprocess.Popen | None, out=None) -> None:  # noqa: ANN001 - the log file object, or None
    """Stop a child server (SIGTERM, then SIGKILL after 10 s) if it runs, and close its log file."""
    if proc is not None and proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
    if out is not None and not out.closed:
        out.close()


def assert_problem(r: httpx.Response, status: int, kind: str) -> dict:
    """r is a problem+json of this status and problem type, with a detail; its body."""
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith(PROBLEM)
    body = r.json()
    assert body["type"].endswith("/" + kind) and body["status"] == status and body["detail"], body
    return body


def assert_documented(client: httpx.Client, method: str, path: str, status: int) -> None:
    """The server's OpenAPI document lists `status` among the answers of `method path` (a path template)."""
    op = client.get("/openapi.json").json()["paths"][path][method.lower()]
    listed = list(op["responses"])
    assert str(status) in listed, f"{method} {path} answers {status}, its OpenAPI lists {listed}"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Server:
    def __init__(self, store: Path | None = None, token: str | None = None, *args: str) -> None:
        self.store, self.token, self.args = store, token, args
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None
        self.log = Path(os.environ.get("TMPDIR", "/tmp")) / f"affordkb-serve-{self.port}.log"

    def start(self) -> Server:
        cmd = [sys.executable, "-m", "affordkb.cli", "serve", "--port", str(self.port), *self.args]
        if self.store is not None:
            cmd += ["--store", str(self.store)]
        if self.token is not None:
            cmd += ["--token", self.token]
        env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
        self._out = open(self.log, "w")
        self.proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=self._out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + STARTUP_S
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"affordkb serve exited with {self.proc.returncode}:\n{self.log.read_text()}")
            try:
                if httpx.get(self.url + "/health", timeout=1).status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"affordkb serve did not answer in {STARTUP_S} s:\n{self.log.read_text()}")

    def client(self, token: str | None = "default", timeout: float = 30) -> httpx.Client:
        token = self.token if token == "default" else token
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        return httpx.Client(base_url=self.url, headers=headers, timeout=timeout)

    def kill9(self) -> None:
        kill9(self.proc)

    def stop(self) -> None:
        stop(self.proc, getattr(self, "_out", None))
