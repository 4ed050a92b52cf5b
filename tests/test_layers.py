"""The import contract: layers import downward only (DESIGN.md, "The way of the data").

Every module under src/affordkb is parsed with ``ast`` (imports inside functions count as much as those at the
top), and each import of an affordkb module is judged by the layers below, lowest first. A package may import
its own modules and any layer below its own; packages that share a layer do not import each other;
``affordkb.paths`` and ``affordkb`` itself (its ``__init__``) are for everyone. A module that belongs to no
layer fails too: a new package takes its place in LAYERS on purpose.

The command line (cli.py) is the top layer of its own: it mounts the HTTP service (``affordkb serve``) and the
task runs (``affordkb run``), so it imports ``affordkb.api`` and ``affordkb.tasks``, which do not import each
other nor cli.py. (DESIGN.md lists tasks, api and cli as one layer; a layer above them says the same with no
exception to keep.)
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "affordkb"

LAYERS: list[tuple[str, ...]] = [
    ("kb",),
    ("objects", "geometry"),
    ("perception",),
    ("pose", "grasp"),
    ("sim",),
    ("execution",),
    ("pipeline",),  # pipeline.py and demo.py
    ("tasks", "api"),
    ("cli",),  # cli.py: mounts api (serve) and tasks (run)
]
# Top-level modules that belong to another's unit.
MODULES = {"demo": "pipeline", "perceived_scene": "pipeline", "regrasp": "pipeline"}
FOR_ALL = {"paths", "params_file", "__init__"}  # affordkb.paths, the parameter-file reader, and affordkb itself
LEVEL = {unit: i for i, layer in enumerate(LAYERS) for unit in layer}


@dataclass(frozen=True)
class Import:
    module: str  # the importing module, dotted
    where: str  # its file, from src/
    line: int
    target: str  # the imported module, dotted
    text: str  # the import statement as written

    def __str__(self) -> str:
        return f"{self.module} ({self.where}:{self.line}): {self.text}"


def module_name(path: Path, root: Path = PACKAGE) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def unit(module: str) -> str:
    """The layer unit of an affordkb module: its top-level package or module under affordkb."""
    parts = module.split(".")
    top = parts[1] if len(parts) > 1 else "__init__"
    return MODULES.get(top, top)


def exists(module: str, root: Path = PACKAGE) -> bool:
    base = root.parent.joinpath(*module.split("."))
    return base.with_suffix(".py").is_file() or (base / "__init__.py").is_file()


def imports(path: Path, root: Path = PACKAGE) -> list[Import]:
    """Every import of an affordkb module in one file, wherever it stands (module body, function, class)."""
    module = module_name(path, root)
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    where = str(path.relative_to(root.parent))
    source_text = path.read_text()
    out = []
    for node in ast.walk(ast.parse(source_text, filename=str(path))):
        if isinstance(node, ast.Import):
            text = ast.get_source_segment(source_text, node)
            out += [Import(module, where, node.lineno, a.name, text) for a in node.names
                    if a.name == "affordkb" or a.name.startswith("affordkb.")]
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolved against the importing module's package
                parts = package.split(".")
                source = ".".join(parts[: len(parts) - (node.level - 1)] + ([node.module] if node.module else []))
            else:
                source = node.module or ""
            if source != "affordkb" and not source.startswith("affordkb."):
                continue
            text = ast.get_source_segment(source_text, node)
            # `from affordkb.sim import measure` imports the module affordkb.sim.measure.
            targets = [f"{source}.{a.name}" for a in node.names if exists(f"{source}.{a.name}", root)]
            out += [Import(module, where, node.lineno, t, text) for t in targets or [source]]
    return sorted(out, key=lambda i: (i.line, i.target))


def back_arrows(root: Path = PACKAGE) -> list[str]:
    """One line per import against the layers: the module, its file and line, the import, and why."""
    bad = []
    for path in sorted(root.rglob("*.py")):
        for imp in imports(path, root):
            src, dst = unit(imp.module), unit(imp.target)
            if src == dst or dst in FOR_ALL:
                continue
            if src not in LEVEL:
                bad.append(f"{imp}: {imp.module} belongs to no layer (add {src!r} to LAYERS)")
            elif dst not in LEVEL:
                bad.append(f"{imp}: {imp.target} belongs to no layer (add {dst!r} to LAYERS)")
            elif LEVEL[dst] == LEVEL[src]:
                bad.append(f"{imp}: {src} and {dst} share a layer and do not import each other")
            elif LEVEL[dst] > LEVEL[src]:
                bad.append(f"{imp}: {src} (layer {LEVEL[src]}) imports {dst} (layer {LEVEL[dst]}), a layer above it")
    return bad


def test_every_import_points_down():
    bad = back_arrows()
    layers = "; ".join(", ".join(layer) for layer in LAYERS)
    assert not bad, f"imports against the layers (lowest first: {layers}):\n" + "\n".join(bad)


def test_every_module_is_in_a_layer():
    units = {unit(module_name(p)) for p in PACKAGE.rglob("*.py")}
    assert units - FOR_ALL <= set(LEVEL), sorted(units - FOR_ALL - set(LEVEL))


def test_the_checker_finds_imports_in_functions_relative_ones_and_names_them(tmp_path):
    root = tmp_path / "affordkb"
    for f in ("__init__.py", "paths.py", "kb/__init__.py", "kb/probe.py", "sim/__init__.py", "sim/measure.py",
              "grasp/__init__.py", "grasp/plan.py"):
        (root / f).parent.mkdir(parents=True, exist_ok=True)
        (root / f).write_text("")
    (root / "kb" / "probe.py").write_text(
        "from affordkb import paths\nfrom . import errors\n\n\ndef f():\n"
        "    from affordkb.sim import measure\n    from ..grasp import plan\n")
    found = [(i.line, i.target) for i in imports(root / "kb" / "probe.py", root)]
    assert found == [(1, "affordkb.paths"), (2, "affordkb.kb"), (6, "affordkb.sim.measure"), (7, "affordkb.grasp.plan")]
    bad = back_arrows(root)
    assert len(bad) == 2, bad
    assert bad[0].startswith("affordkb.kb.probe (affordkb/kb/probe.py:6): from affordkb.sim import measure: kb ")
    assert bad[1].startswith("affordkb.kb.probe (affordkb/kb/probe.py:7): from ..grasp import plan: kb ")
