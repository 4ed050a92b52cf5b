"""A real `oxigraph serve` on a loopback port over a folder, as a child process: the store that several
`affordkb serve` processes share (--store-url)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest
from api_server import free_port, kill9, stop

STARTUP_S = 30


def oxigraph_binary() -> str:
    """The `oxigraph` command of this venv (the oxigraph package, in the api extra, which `make test` installs): a
    failure without it, not a skip, so that a broken install cannot pass for a tested shared store."""
    here = Path(sys.executable).with_name("oxigraph")
    found = str(here) if here.is_file() else shutil.which("oxigraph")
    if found is None:
        pytest.fail("no `oxigraph` command: pip install oxigraph==0.5.13 (the api extra) to test the shared store")
    return found


class OxigraphServer:
    """`oxigraph serve --location DIR --bind 127.0.0.1:PORT`; start() again after kill9() reopens the same folder."""

    def __init__(self, location: Path) -> None:
        self.location = location
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log = location.with_name(location.name + ".log")
        self.proc: subprocess.Popen | None = None

    def start(self) -> OxigraphServer:
        cmd = [oxigraph_binary(), "serve", "--location", str(self.location), "--bind", f"127.0.0.1:{self.port}"]
        self._out = open(self.log, "a")
        self.proc = subprocess.Popen(cmd, stdout=self._out, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + STARTUP_S
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"oxigraph serve exited with {self.proc.returncode}:\n{self.log.read_text()}")
            try:
                r = httpx.post(self.url + "/query", content="ASK {}", timeout=1,
                               headers={"Content-Type": "application/sparql-query"})
                if r.status_code == 200:
                    return self
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"oxigraph serve did not answer in {STARTUP_S} s:\n{self.log.read_text()}")

    def select(self, query: str) -> list[dict]:
        """A SELECT asked of the server directly (what it holds, whatever the services think)."""
        r = httpx.post(self.url + "/query", content=query, timeout=30, headers={
            "Content-Type": "application/sparql-query", "Accept": "application/sparql-results+json"})
        r.raise_for_status()
        return r.json()["results"]["bindings"]

    def kill9(self) -> None:
        kill9(self.proc)
        self._out.close()

    def stop(self) -> None:
        stop(self.proc, getattr(self, "_out", None))
