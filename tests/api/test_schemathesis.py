"""A schemathesis run against our OpenAPI spec, on the live server: no request makes it answer 5xx, and every
status it answers is one the spec documents for that route."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from api_server import KITCHEN, TOKEN

pytest.importorskip("schemathesis")


@pytest.mark.slow
def test_no_server_errors(server, client, tmp_path):
    # The spec's example scene id is "kitchen": make it exist so that the generated queries reach Prolog.
    r = client.post("/scenes", params={"id": "kitchen"}, content=KITCHEN, headers={"Content-Type": "text/turtle"})
    assert r.status_code in (201, 409), r.text
    st = shutil.which("st", path=str(Path(sys.executable).parent)) or shutil.which("st")
    assert st, "schemathesis's `st` command is not installed"
    cmd = [st, "run", f"{server.url}/openapi.json", "--checks", "not_a_server_error,status_code_conformance",
           "--max-examples", "20", "--seed", "7", "--header", f"Authorization: Bearer {TOKEN}",
           "--generation-database", "none", "--workers", "1", "--request-timeout", "30", "--no-color",
           "--report", "junit", "--report-dir", str(tmp_path)]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and "Server error" not in run.stdout, run.stdout[-6000:] + run.stderr[-2000:]
    assert " passed" in run.stdout  # it did test something
    # The server still answers after the run.
    assert client.get("/health").json()["status"] == "ok"
