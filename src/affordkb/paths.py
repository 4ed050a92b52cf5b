"""Where the project's data lives: ontology/, kb/ and rules/ sit beside src/ in the repository."""

from __future__ import annotations

import os
from pathlib import Path


def root() -> Path:
    """The folder holding ontology/, kb/ and rules/ (AFFORDKB_HOME overrides the source checkout)."""
    env = os.environ.get("AFFORDKB_HOME")
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for parent in here.parents:
        if (parent / "rules" / "load.pl").is_file() and (parent / "ontology").is_dir():
            return parent
    raise FileNotFoundError(
        "cannot find affordkb's rules/ and ontology/ folders; install from a checkout (pip install -e .) "
        "or set AFFORDKB_HOME to the repository folder"
    )


def ontology_file() -> Path:
    return root() / "ontology" / "affordkb.ttl"


def shapes_file() -> Path:
    return root() / "ontology" / "shapes.ttl"


def kb_files() -> list[Path]:
    """Background knowledge in load order, the same list rules/load.pl loads."""
    r = root()
    return [r / "ontology" / "affordkb.ttl", r / "kb" / "objects.ttl", r / "kb" / "tasks.ttl", r / "kb" / "params.ttl",
            r / "kb" / "libero.ttl"]


def rules_loader() -> Path:
    return root() / "rules" / "load.pl"


def bridge_file() -> Path:
    return Path(__file__).resolve().parent / "kb" / "bridge.pl"
