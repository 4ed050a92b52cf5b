"""What of the simulator the robot may read, and a guard that refuses the rest in a perceived run.

In ``--perception perceived`` nothing downstream of the camera may read the simulator's state. The robot's own
senses are allowed: its joint state and end-effector pose, the gripper's width and force, the clock, and the
frames its cameras render. Everything else (object poses, joints of fixtures, contacts, the models' geometry and
centres of mass) is the oracle. Every such read in ``sim`` goes through :func:`oracle_read`, which raises
:class:`OracleRead` while a perceived run's decisions are being made (:func:`perceived`), unless it happens
:func:`outside` them: the judge measuring an outcome after the fact, the experimenter moving an object (a
disturbance), or a part of the harness that is scripted and says so (the placement of a carried object).
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager


class OracleRead(RuntimeError):
    """A perceived run's decision read the simulator's state; the message names the read."""


# Why the reads now happening on this thread are not the robot's (innermost last): per thread, since the HTTP
# service runs each simulated scene on a thread of its own.
_local = threading.local()


def _outside() -> list[str]:
    if not hasattr(_local, "why"):
        _local.why = []
    return _local.why


def oracle_read(env, what: str) -> None:
    """Called by every read of the simulator's object state; raises OracleRead in a perceived run's decisions."""
    if getattr(env, "perceived_run", False) and not _outside():
        raise OracleRead(f"{what} reads the simulator's state in a perceived run (only the robot's own joint state, "
                         "gripper width and force, the clock and rendered frames may be read)")


@contextmanager
def perceived(env) -> Iterator[None]:
    """Within the block ``env`` refuses oracle reads (see the module)."""
    before = getattr(env, "perceived_run", False)
    env.perceived_run = True
    try:
        yield
    finally:
        env.perceived_run = before


@contextmanager
def outside(why: str) -> Iterator[None]:
    """Reads in the block are not the robot's decisions: ``why`` says whose they are (the judge, a disturbance)."""
    _outside().append(why)
    try:
        yield
    finally:
        _outside().pop()
