"""LIBERO's own environments on robosuite 1.5 (rpent-libero): its suites' scenes, init states and success checks.

``install`` finds LIBERO's code and asset wheels and writes the config LIBERO reads (without it, importing
``libero.libero`` stops to ask for paths on stdin). ``env`` makes LIBERO's environment for a BDDL file with the
controller our skills drive. Nothing here imports LIBERO until a LIBERO task is asked for: without the extra
(`make libero`), :func:`install.require` says how to get it.
"""
