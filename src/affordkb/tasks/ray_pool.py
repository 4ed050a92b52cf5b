"""Trials on Ray actors: `affordkb run --engine ray` (the ``ray`` extra).

One actor per worker slot (``--workers N``), each asking for one CPU and holding what a local worker holds
(:class:`~affordkb.tasks.executor.WorkerContext`: the Prolog engine, the store, the scene-graph builder and its
models), so nothing is loaded per trial. The driver keeps one trial in flight per actor and writes every row
itself through the runner's ResultLog, as the local pool does, so a run is resumable after ``kill -9`` of the
driver. An actor that dies (its process killed, its node lost) takes only its trial with it: the driver makes a
new actor and gives the trial to it, and the row is recorded once; a trial that killed two actors is recorded
as an error, as a trial that broke two local pools is.

The actors run affordkb from the Python that runs Ray's workers on their node (for a cluster, the one that ran
``ray start``), with the driver's AFFORDKB_*, MUJOCO_GL, PYOPENGL_PLATFORM, HF_HUB_OFFLINE and PYTHONPATH and
its working directory where that exists: every node needs affordkb installed (``pip install -e '.[sim,ray]'`` from
a checkout of the driver's commit); code is not shipped to the nodes, and an actor whose node runs another commit,
other knowledge files or other package versions is refused (:func:`check_actor`) unless the run allows mixing.

Ray is imported here only, and only when a run asks for it.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from pathlib import Path

from affordkb.tasks import runner
from affordkb.tasks.runner import ResultLog, Trial, Videos

INSTALL = "pip install 'affordkb[ray]'"
FORWARDED = ("MUJOCO_GL", "PYOPENGL_PLATFORM", "HF_HUB_OFFLINE", "PYTHONPATH")
# Test-only: a file path; the first actor to start a trial while the file does not exist makes it and dies at
# once (os._exit, as a crash in native code), so a test sees a trial whose actor died retried and counted once.
EXIT_HOOK = "AFFORDKB_RAY_TEST_EXIT_ONCE"


def require_ray():
    """The ray module, or a ValueError (a user error) that says what to install."""
    try:
        import ray
    except ImportError as e:
        raise ValueError(f"--engine ray needs Ray, the 'ray' extra: {INSTALL} ({e})") from None
    return ray


class TrialActor:
    """One worker slot on the cluster: a process that holds a WorkerContext across its trials."""

    def __init__(self, cwd: str) -> None:
        if Path(cwd).is_dir():  # the driver's working directory, where this node has it
            os.chdir(cwd)
        runner._init_worker()  # the thread limits and the WorkerContext, as a local worker

    def ready(self) -> tuple[str, dict]:
        """Where the actor runs, and the provenance its rows will record (its node's code, data and versions)."""
        import socket

        return f"{socket.gethostname()} pid {os.getpid()}", runner.provenance()

    def run(self, trial: Trial, videos: Videos | None) -> dict:
        marker = os.environ.get(EXIT_HOOK)
        if marker:
            try:
                open(marker, "x").close()  # noqa: SIM115 (made once, by one actor)
                os._exit(1)
            except FileExistsError:
                pass
        return runner.run_trial_in_worker(trial, videos)


def check_actor(where: str, theirs: dict, allow_mixed: bool = False) -> None:
    """Refuse (MixedRows) an actor whose node would make rows of another experiment than the driver's: another
    code version, other data files or other software versions (:func:`runner.provenance`). Code is not shipped
    to the nodes, so each runs what it has installed; with `allow_mixed` its rows still record their own."""
    here = runner.provenance()
    diff = [f"{k} {runner.shown(theirs.get(k) or 'unrecorded')} (the driver: {runner.shown(v)})"
            for k, v in here.items() if theirs.get(k) != v]
    if not diff:
        return
    what = f"the Ray actor on {where} would make rows of another experiment than this driver: " + "; ".join(diff)
    if allow_mixed:
        print(f"affordkb run: {what} (--allow-mixed: its trials' rows record its versions)", file=sys.stderr)
        return
    raise runner.MixedRows(what + ". Every node needs a checkout of the driver's commit installed (pip install -e, "
                           "a pip-installed release reports its version, not a commit), the same knowledge files "
                           "and packages; or pass --allow-mixed (the report then names every version)")


def run_ray(todo: list[Trial], workers: int, done: dict, log: ResultLog, bar, videos: Videos | None = None,
            address: str | None = None, allow_mixed: bool = False) -> None:
    """Runs `todo` on `workers` actors of the Ray cluster at `address` ("auto", "HOST:PORT"; None: a local
    instance started for the run, as ``ray.init()`` does) and records each row as it comes. Raises MixedRows
    when an actor's node runs another code, data or software version (:func:`check_actor`)."""
    ray = require_ray()
    from ray.exceptions import RayError, RayTaskError

    from affordkb.tasks.executor import error_row

    if not todo:
        return
    slots = min(workers, len(todo))
    _connect(ray, address, slots)
    if videos is not None:  # the actors write them: a path that means the same from any working directory
        videos = dataclasses.replace(videos, folder=str(Path(videos.folder).resolve()))
    actor = ray.remote(num_cpus=1, max_restarts=0, max_task_retries=0)(TrialActor)
    actors: list = [None] * slots
    pending: dict = {}  # ObjectRef -> (slot, the trial it runs, or None for the actor's ready())
    queue, crashes = list(todo), {}

    def start(slot: int) -> None:
        actors[slot] = actor.remote(os.getcwd())
        pending[actors[slot].ready.remote()] = (slot, None)

    def feed(slot: int) -> None:
        if queue:
            t = queue.pop(0)
            pending[actors[slot].run.remote(t, videos)] = (slot, t)

    try:
        for s in range(slots):
            start(s)
        bar.set_description(f"trials (ray, {slots} actors)")
        while queue or any(t is not None for _, t in pending.values()):
            [ref], _ = ray.wait(list(pending), num_returns=1)
            slot, t = pending.pop(ref)
            try:
                row = ray.get(ref)
            except RayError as e:
                if t is None:  # the actor's __init__ failed: no trial can run there
                    raise ValueError(f"a Ray actor could not start (every node needs affordkb installed in the "
                                     f"Python that runs Ray's workers: pip install 'affordkb[sim,ray]'): {e}") from None
                if isinstance(e, RayTaskError):  # the call raised past run_trial_in_worker's guard: the trial broke
                    runner._record(error_row(t, e), done, log, bar)
                    feed(slot)
                    continue
                # The actor died (RayActorError), or its node, or what it returned was lost.
                crashes[t.key] = crashes.get(t.key, 0) + 1
                again = crashes[t.key] < 2
                print(f"affordkb run: the Ray actor running {t.task} {t.method} #{t.trial} died ({type(e).__name__}); "
                      + ("the trial goes to a new actor" if again else "it killed two: recorded as an error"),
                      file=sys.stderr)
                if again:
                    queue.insert(0, t)
                else:
                    runner._record(error_row(t, RuntimeError("its Ray actor died twice while running it")),
                                   done, log, bar)
                ray.kill(actors[slot])
                start(slot)
                continue
            if t is None:
                check_actor(*row, allow_mixed)
            else:
                runner._record(row, done, log, bar)
            feed(slot)
    finally:
        for a in actors:
            if a is not None:
                ray.kill(a)
        ray.shutdown()


def _connect(ray, address: str | None, workers: int) -> None:
    env = {v: os.environ[v] for v in FORWARDED if v in os.environ}
    env.update({v: val for v, val in os.environ.items() if v.startswith("AFFORDKB_")})
    env.update(dict.fromkeys(runner.THREAD_VARIABLES, "1"))
    kwargs: dict = {"runtime_env": {"env_vars": env}, "logging_level": "WARNING"}
    if address is None:  # a local instance for this run, with a CPU for every worker asked for
        kwargs["num_cpus"] = max(workers, os.cpu_count() or 1)
    where = f"the Ray cluster at {address}" if address else "a local Ray instance"
    try:
        ray.init(address=address, **kwargs)
    except (ConnectionError, RuntimeError, ValueError) as e:
        raise ValueError(f"cannot start or reach {where}: {e}") from None
    cpus = ray.cluster_resources().get("CPU", 0)
    nodes = sum(n.get("Alive", False) for n in ray.nodes())
    print(f"affordkb run: {workers} Ray actors of 1 CPU on {where} ({nodes} nodes, {cpus:g} CPUs)", file=sys.stderr)
    if cpus < workers:
        print(f"affordkb run: the cluster has {cpus:g} CPUs for {workers} actors: some wait for a CPU",
              file=sys.stderr)
