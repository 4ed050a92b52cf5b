"""Goal checks: a spec's On/In/Open/Close atoms measured in a running environment.

The predicates are LIBERO's, as :mod:`affordkb.sim.measure` defines them:

- ``On(a, b)``: ``measure.on`` (contact, b not above a, within 3 cm horizontally); b may be the table;
- ``On(a, <host>_<region>)`` and ``In(a, <host>_<region>)``: a touches the host and a's origin lies in
  that region of the host (``measure.inside``), which is how LIBERO judges On with a region of an
  object (``wine_rack_1_top_region``) too;
- ``On|In(a, <table>_<region>)``: a touches the table and a's origin lies over one of the region's
  ranges (as the file gives them, in the table's frame, see :mod:`affordkb.tasks.scenes`);
- ``In(a, b)``: a in b's first region;
- ``Open(f)`` / ``Close(f)``, f a fixture or one of its regions: the joint beyond its open / closed
  threshold (``measure.is_open`` / ``measure.is_closed``).

Other predicates (LIBERO's TurnOn, Up...) have no measurement here and raise ``ValueError``.

:func:`goal_success` and :func:`goal_progress` make a goal the success test (and shaped reward) of an
environment (``AffordEnv.set_success``): robosuite's ``reward`` and ``_check_success`` then answer the task.
"""

from __future__ import annotations

from collections.abc import Callable

from affordkb.sim import measure
from affordkb.tasks.bddl import And, Atom, TaskSpec, evaluate, goal_atoms

SUPPORTED = ("on", "in", "open", "close")


def _ref(names: dict, name: str):
    try:
        return names[name]
    except KeyError:
        raise KeyError(f"{name!r} has no sim name; names: {sorted(names)}") from None


def _over_table_region(env, obj: str, ranges) -> bool:
    if not measure.touching(env, obj, "table"):
        return False
    x, y = env.object_pose(obj)[0][:2]
    return any(x0 <= x <= x1 and y0 <= y <= y1 for x0, y0, x1, y1 in ranges)


def atom_holds(env, spec: TaskSpec, atom: Atom, names: dict) -> bool:
    """Whether one atom holds now.

    Args:
        env: The running environment.
        atom: An atom of the goal.
        spec: The spec the atom is from (for the ranges of table regions).
        names: BDDL name -> sim name, region full name -> (host, region) (:attr:`TaskScene.names`).

    Raises:
        ValueError: A predicate we cannot measure.
    """
    p = atom.predicate
    if p not in SUPPORTED:
        raise ValueError(f"{atom}: predicate {p!r} cannot be measured; supported: {', '.join(SUPPORTED)}")
    if p in ("open", "close"):
        ref = _ref(names, atom.args[0])
        fixture = ref if isinstance(ref, str) else ref[0]
        return (measure.is_open if p == "open" else measure.is_closed)(env, fixture)
    a_ref, b_ref = _ref(names, atom.args[0]), _ref(names, atom.args[1])
    if not isinstance(a_ref, str):
        raise ValueError(f"{atom}: {atom.args[0]} is a region; only objects can be {p} something")
    if isinstance(b_ref, str):
        if p == "on":
            return measure.on(env, a_ref, b_ref)
        return measure.inside(env, a_ref, b_ref)
    host, region = b_ref
    if host == "table":
        return _over_table_region(env, a_ref, spec.regions[atom.args[1]].ranges)
    return measure.inside(env, a_ref, host, region)


def goal_atoms_status(env, spec: TaskSpec, names: dict) -> dict[str, bool]:
    """Each distinct atom of the goal (as text, e.g. ``(on bowl_1 plate_1)``) -> whether it holds now."""
    out: dict[str, bool] = {}
    for atom in goal_atoms(spec.goal):
        key = str(atom)
        if key not in out:
            out[key] = atom_holds(env, spec, atom, names)
    return out


def goal_satisfied(env, spec: TaskSpec, names: dict) -> bool:
    """Whether the goal expression (And/Or/Not of atoms) holds now."""
    status = goal_atoms_status(env, spec, names)
    return evaluate(spec.goal, lambda a: status[str(a)])


def _measurable(spec: TaskSpec, names: dict) -> None:
    """Raises, before any step, what :func:`atom_holds` would raise at the first: a predicate or name we lack."""
    for atom in goal_atoms(spec.goal):
        if atom.predicate not in SUPPORTED:
            raise ValueError(f"{atom}: predicate {atom.predicate!r} cannot be measured; "
                             f"supported: {', '.join(SUPPORTED)}")
        for name in atom.args:
            _ref(names, name)


def goal_success(spec: TaskSpec, names: dict) -> Callable[[object], bool]:
    """The goal as an environment's success test, ``success(env) -> bool`` (``AffordEnv.set_success``).

    Raises:
        ValueError, KeyError: The goal has an atom that cannot be measured, or a name with no sim name.
    """
    _measurable(spec, names)

    def success(env) -> bool:
        return goal_satisfied(env, spec, names)

    return success


def goal_progress(spec: TaskSpec, names: dict) -> Callable[[object], float]:
    """The share of the goal's conjuncts (the children of a top-level And, else the goal itself) that hold now,
    ``progress(env) -> float`` in [0, 1]: 1 exactly when the goal holds (a shaped reward's ``progress``)."""
    _measurable(spec, names)
    parts = spec.goal.children if isinstance(spec.goal, And) else (spec.goal,)

    def progress(env) -> float:
        status = goal_atoms_status(env, spec, names)
        return sum(evaluate(p, lambda a: status[str(a)]) for p in parts) / len(parts) if parts else 1.0

    return progress
