"""The plunit unit beside src/affordkb/kb/sandbox.pl (tests/rules runs those beside rules/ only)."""

import subprocess

from api_server import ROOT


def test_sandbox_plunit():
    goal = "consult('rules/load.pl'), consult('src/affordkb/kb/bridge.pl'), consult('src/affordkb/kb/sandbox.plt')"
    r = subprocess.run(["swipl", "-q", "--on-warning=status", "--on-error=status", "-g", goal, "-g", "run_tests",
                        "-t", "halt"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
