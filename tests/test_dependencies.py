"""Every third-party import is declared, and the lock pins every declared distribution.

Imports are read with ``ast`` (those inside functions count as much as those at the top). An import name is
mapped to the distributions that provide it through ``importlib.metadata``; the standard library is
``sys.stdlib_module_names``. Modules under src/ must be covered by the core dependencies or an extra;
tests/ and bench/ may use the ``dev`` extra too (any extra: the suite runs with all of them). The lock
(requirements.lock and requirements-libero.lock, written by ``make lock``) must pin every distribution
pyproject.toml names, at a version its specifier admits, and keep the environment to one cv2
(opencv-python-headless) and torch's CPU build.
"""

from __future__ import annotations

import ast
import re
import sys
from collections import defaultdict
from functools import lru_cache
from importlib import metadata
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from Python 3.11")
packaging_requirements = pytest.importorskip("packaging.requirements")

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "affordkb"
LOCK = ROOT / "requirements.lock"
LIBERO_LOCK = ROOT / "requirements-libero.lock"  # the libero extra's pins, installed by `make libero`
PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s\\;]+)", re.M)


def norm(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


@lru_cache(maxsize=1)
def declared() -> dict[str, dict[str, object]]:
    """{group: {normalised name: Requirement}}, group "core" for [project] dependencies."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    groups = {"core": project.get("dependencies", []), **project.get("optional-dependencies", {})}
    out = {}
    for group, reqs in groups.items():
        parsed = [packaging_requirements.Requirement(r) for r in reqs]
        out[group] = {norm(r.name): r for r in parsed}
    return out


@lru_cache(maxsize=1)
def _packages_distributions() -> dict[str, list[str]]:
    return metadata.packages_distributions()


def providers(top: str) -> set[str]:
    """Normalised names of the installed distributions that provide the import name `top`."""
    dists = {norm(d) for d in _packages_distributions().get(top, ())}
    if not dists:
        # Python 3.11's packages_distributions() infers top-level names from .py files only, so an extension
        # module at the top of site-packages (small_gicp.cpython-311-x86_64-linux-gnu.so) is missed: ask the
        # distribution of the same name for it.
        try:
            files = metadata.distribution(top).files or ()
        except metadata.PackageNotFoundError:
            files = ()
        if any(len(f.parts) == 1 and f.name.split(".")[0] == top for f in files):
            dists = {norm(top)}
    return dists


def _statements(body):
    """Every statement, nested ones included (an import is a statement: no need to walk expressions)."""
    for node in body:
        yield node
        for field in ("body", "orelse", "finalbody", "handlers", "cases"):
            yield from _statements(getattr(node, field, None) or ())


def imports(paths: list[Path]) -> dict[str, list[str]]:
    """Top-level third-party import names -> where ("file:line"), absolute imports only."""
    found: dict[str, list[str]] = defaultdict(list)
    for path in paths:
        for node in _statements(ast.parse(path.read_text(), filename=str(path)).body):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                if top not in sys.stdlib_module_names and top != "__future__":
                    found[top].append(f"{path.relative_to(ROOT)}:{node.lineno}")
    return found


def undeclared(found: dict[str, list[str]], allowed: set[str], local: set[str]) -> list[str]:
    problems = []
    for top, where in sorted(found.items()):
        if top in local:
            continue
        dists = providers(top) or {norm(top)}  # not installed here: the name itself, if declared
        if not dists & allowed:
            problems.append(f"{top} (provided by {', '.join(sorted(dists))}) imported at {', '.join(where[:3])}")
    return problems


def all_declared() -> set[str]:
    return {name for group in declared().values() for name in group}


def test_src_imports_are_declared():
    found = imports(sorted(SRC.rglob("*.py")))
    assert "numpy" in found and "rdflib" in found  # the scan sees imports at all
    problems = undeclared(found, all_declared(), local={"affordkb"})
    assert not problems, "imported under src/ but named by no dependency group of pyproject.toml:\n" + "\n".join(
        problems)


def test_tests_and_bench_imports_are_declared():
    paths = sorted([*(ROOT / "tests").rglob("*.py"), *(ROOT / "bench").rglob("*.py")])
    # helper modules beside the tests (tests/api/api_server.py, tests/pose/scenery.py...) and the packages
    local = {"affordkb", "tests", "bench"} | {p.stem for p in paths} | {
        p.name for d in ("tests", "bench") for p in (ROOT / d).rglob("*") if p.is_dir()}
    problems = undeclared(imports(paths), all_declared(), local)
    assert not problems, "imported by tests/ or bench/ and not declared (the `dev` extra is theirs):\n" + "\n".join(
        problems)


@lru_cache(maxsize=1)
def lock_pins() -> dict[str, str]:
    assert LOCK.is_file(), "requirements.lock is missing: `make lock` writes it"
    assert LIBERO_LOCK.is_file(), "requirements-libero.lock is missing: `make lock` writes it"
    return {norm(name): version for lock in (LOCK, LIBERO_LOCK) for name, version in PIN.findall(lock.read_text())}


def test_lock_pins_every_declared_distribution():
    pins = lock_pins()
    missing, outside = [], []
    for group, reqs in declared().items():
        for name, req in reqs.items():
            if name not in pins:
                missing.append(f"{req} ({group})")
            elif not req.specifier.contains(pins[name], prereleases=True):
                outside.append(f"{req} ({group}): the lock has {pins[name]}")
    assert not missing and not outside, (
        "requirements.lock is out of date with pyproject.toml: run `make lock`\n"
        + "\n".join([*(f"not pinned: {m}" for m in missing), *(f"pin outside the range: {o}" for o in outside)]))


def test_lock_has_one_cv2_and_the_cpu_torch():
    pins = lock_pins()
    assert "opencv-python" not in pins, "the lock has opencv-python beside opencv-python-headless (LOCK_EXCLUDES)"
    assert "opencv-python-headless" in pins
    assert pins["torch"].endswith("+cpu"), f"torch {pins['torch']} is not the CPU build"


def test_one_cv2_installed():
    dists = providers("cv2")
    if not dists:
        pytest.skip("no cv2 installed here (the sim extra)")
    assert dists == {"opencv-python-headless"}, f"cv2 comes from {sorted(dists)}: `make` keeps only the headless one"
