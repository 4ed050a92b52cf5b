"""The built-in suite: the paper's 16 tasks (Table IV) as BDDL files on our part-annotated objects.

Each task is a file in ``suite/`` (LIBERO's dialect plus our ``:task``, ``:variants``, ``:grasp_part``
and ``:clutter`` sections, see :mod:`affordkb.tasks.bddl`). :data:`SUITE` holds them in the paper's
order with the paper's figures; :data:`GROUPS` names sets of tasks: ``suite`` (all 16) and ``clutter``
(the pick-from-clutter task that Table III runs per method).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from affordkb.tasks.bddl import TaskSpec, load_bddl

SUITE_DIR = Path(__file__).with_name("suite")


@dataclass(frozen=True)
class SuiteTask:
    """A task of the suite.

    Attributes:
        slug: Its name on the command line and the file's stem.
        title: The paper's row name in Table IV.
        spec_path: The BDDL file.
        reasoning: The paper marks it as needing reasoning (geometry-only grasping gets 0% overall).
        paper: The paper's Table IV figures (%): ``geom``, ``llm``, ``ours`` (overall success),
            ``pick_wo``, ``place_wo`` (without reasoning), ``pick_w``, ``place_w`` (with reasoning).
    """

    slug: str
    title: str
    spec_path: Path
    reasoning: bool
    paper: dict[str, int] = field(default_factory=dict)


_KEYS = ("geom", "llm", "ours", "pick_wo", "place_wo", "pick_w", "place_w")

# slug, title, reasoning, Table IV: overall Geom/LLM/Ours | w/o reasoning Pick/Place | w/ reasoning Pick/Place
_ROWS = (
    ("put_mug_in_microwave", "Put mug in microwave", True, (0, 85, 100, 100, 0, 100, 100)),
    ("book_to_caddy_compartment", "Pick book to compartment", True, (0, 80, 95, 100, 0, 100, 95)),
    ("bowl_drawer_to_plate", "Bowl drawer to plate", False, (95, 90, 100, 95, 95, 100, 100)),
    ("wine_bottle_on_rack", "Wine bottle on rack", False, (100, 85, 100, 100, 100, 100, 100)),
    ("box_and_butter_in_basket", "Box and butter in basket", False, (90, 95, 100, 90, 90, 100, 100)),
    ("bowl_near_cookie_box_to_plate", "Bowl near cookie to plate", False, (90, 90, 100, 90, 90, 100, 100)),
    ("cut_avoid_blade_grasp", "Cut (avoid blade grasp)", True, (0, 60, 95, 100, 0, 100, 95)),
    ("place_in_container", "Place in container", False, (95, 95, 100, 95, 95, 100, 100)),
    ("use_tool_functional_grasp", "Use tool (functional grasp)", True, (0, 70, 100, 100, 0, 100, 100)),
    ("pick_from_clutter", "Pick from clutter", True, (0, 75, 100, 0, 0, 100, 100)),
    ("multi_object_reasoning", "Multi-object reasoning", True, (0, 80, 100, 0, 0, 100, 100)),
    ("grasp_soft_deformables", "Grasp soft deformables", False, (50, 40, 50, 50, 50, 50, 50)),
    ("grasp_slippery_surfaces", "Grasp slippery surfaces", True, (0, 30, 50, 0, 0, 50, 50)),
    ("precision_grasp_small_parts", "Precision grasp (small parts)", True, (0, 65, 100, 0, 0, 100, 100)),
    ("grasp_novel_object_shape", "Grasp novel object shape", False, (50, 85, 100, 50, 50, 100, 100)),
    ("grasp_tool_by_functional_parts", "Grasp tool by functional parts", True, (0, 60, 100, 100, 0, 100, 100)),
)

SUITE: dict[str, SuiteTask] = {
    slug: SuiteTask(slug, title, SUITE_DIR / f"{slug}.bddl", reasoning, dict(zip(_KEYS, figures)))
    for slug, title, reasoning, figures in _ROWS
}

CLUTTER = "pick_from_clutter"
GROUPS: dict[str, tuple[str, ...]] = {"all": tuple(SUITE), "suite": tuple(SUITE), "clutter": (CLUTTER,)}


def load_task(slug: str) -> TaskSpec:
    """The spec of a suite task (a KeyError lists the slugs)."""
    return load_bddl(_task(slug).spec_path)


def _task(slug: str) -> SuiteTask:
    try:
        return SUITE[slug]
    except KeyError:
        raise KeyError(f"no suite task {slug!r}; tasks: {', '.join(SUITE)}; groups: {', '.join(GROUPS)}") from None


def resolve_tasks(names: list[str] | tuple[str, ...] | str) -> list[SuiteTask]:
    """Suite tasks for names given on a command line: slugs and groups (``all``, ``suite``, ``clutter``).

    A name may hold several, separated by commas, as ``--method`` takes them. Repeats are dropped; the order is the
    order given (a group in the paper's order).

    Raises:
        KeyError: An unknown name (the message lists the slugs and groups) or no name at all.
    """
    if isinstance(names, str):
        names = [names]
    names = [n for name in names for n in name.split(",") if n]
    if not names:
        raise KeyError(f"no task named; tasks: {', '.join(SUITE)}; groups: {', '.join(GROUPS)}")
    out: list[SuiteTask] = []
    for n in names:
        for slug in GROUPS.get(n, (n,)):
            t = _task(slug)
            if t not in out:
                out.append(t)
    return out
