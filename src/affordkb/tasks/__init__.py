"""Task specs (LIBERO's BDDL dialect), the built-in suite, scenes built from specs and goal checks.

``bddl`` and ``suite`` import no simulator; ``scenes`` and ``goals`` need the ``sim`` extra.
"""
