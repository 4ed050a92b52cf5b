"""The batch runner: trials of suite tasks by several methods, in a process pool, resumable.

Every trial's initial state comes from (run seed, task, trial number) and never from the method, so
every method sees the same scenes and the same disturbances. Results are appended to
``OUT/trials.jsonl`` one line per trial as they finish; a run started again on the same directory
skips the trials already there, so an interrupted run resumes where it stopped.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import sys
import zlib
from collections import Counter
from collections.abc import Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

from affordkb.tasks.methods import Method

RESULTS = "trials.jsonl"


@dataclass(frozen=True)
class Trial:
    """One trial to run: which task, by which method, with which initial state."""

    task: str
    method: str
    trial: int
    seed: int                       # the initial state's seed (the same for every method)
    disturb: tuple[str, ...] = ()
    perception: str = "perceived"   # "perceived" or "oracle" (affordkb.pipeline.Pipeline)
    measure_holding: bool = False   # measure each pick's least holding force (sim.holding)

    @property
    def key(self) -> tuple:
        return (self.task, self.method, self.trial, self.seed, self.disturb, self.perception, self.measure_holding,
                contact_settings())


@dataclass(frozen=True)
class Videos:
    """Which trials of a run keep a rollout video, and where (not part of a trial's key: a video changes nothing a
    trial does). Each trial is recorded into a hidden file in `folder`, kept as ``TASK-METHOD-TRIAL.mp4``
    (``TASK-METHOD-TRIAL-MODE.mp4`` when the run has both perception modes) when it failed, or with `every_trial`."""

    folder: str
    every_trial: bool = False
    name_mode: bool = False

    def recording(self, trial: Trial) -> Path:
        """Where the trial is recorded while it runs."""
        return Path(self.folder) / f".{self.name(trial)}.recording.mp4"

    def name(self, trial: Trial) -> str:
        return f"{trial.task}-{trial.method}-{trial.trial}" + (f"-{trial.perception}" if self.name_mode else "")

    def finish(self, trial: Trial, failed: bool) -> Path | None:
        """Keeps the trial's video (failed, or every trial asked for) under its name, else deletes it; the kept one."""
        part = self.recording(trial)
        if not part.exists():
            return None
        if failed or self.every_trial:
            kept = part.with_name(f"{self.name(trial)}.mp4")
            os.replace(part, kept)
            return kept
        part.unlink()
        return None


def trial_seed(run_seed: int, task: str, trial: int) -> int:
    """A seed that depends on the run seed, the task and the trial number, not on the method."""
    return zlib.crc32(f"{run_seed}:{task}:{trial}".encode()) & 0x7FFFFFFF


def plan_trials(tasks: Iterable[str], methods: Iterable[Method], trials: int, run_seed: int,
                disturb: tuple[str, ...] = (), perception: Iterable[str] = ("perceived",),
                measure_holding: bool = False) -> list[Trial]:
    """Every (trial, task, method, perception mode), trial number first: a run stopped early still has as many
    trials of every task, method and mode, so its report compares like with like."""
    methods, tasks, modes = list(methods), list(tasks), list(perception)
    return [Trial(t, m.name, i, trial_seed(run_seed, t, i), tuple(disturb), mode, measure_holding)
            for i in range(trials) for t in tasks for m in methods for mode in modes]


@lru_cache(maxsize=1)
def contact_settings() -> str:
    """A short fingerprint of the settings a row's physics and sensing depend on: the simulator's contact
    settings and the depth noise (sim/params.json "contact", "depth_noise") and the sim detector's noise
    (perception/detectors/sim_noise.json). A row made under others is another experiment, so the fingerprint is
    part of a trial's key and provenance (the row's "contact")."""
    from affordkb.params_file import read_json
    from affordkb.perception.detectors.sim import NOISE_FILE
    from affordkb.sim.params import PARAMS_FILE

    def data(d: dict) -> dict:
        return {k: v for k, v in d.items() if not k.startswith("_")}

    sim = read_json(PARAMS_FILE)
    settings = {"contact": data(sim["contact"]), "depth_noise": data(sim["depth_noise"]),
                "segmentation_noise": data(read_json(NOISE_FILE))}
    return hashlib.sha256(json.dumps(settings, sort_keys=True).encode()).hexdigest()[:12]


@lru_cache(maxsize=1)
def code_version() -> str:
    """The code a row was made by, for its provenance (the row's "code"): the git commit of the checkout the
    package runs from, with "-dirty-" and a fingerprint of the change when tracked files differ from it (two
    different edits of one commit are two versions); the package version outside a checkout. Not part of a
    trial's key: a resumed run refuses rows of another version unless told (:func:`check_provenance`), and the
    report names every version."""
    import subprocess

    import affordkb

    def git(*args: str) -> str | None:
        try:
            done = subprocess.run(["git", "-C", str(Path(affordkb.__file__).resolve().parent), *args],
                                  capture_output=True, text=True, timeout=10, check=False)
        except (OSError, subprocess.SubprocessError):
            return None
        return done.stdout.strip() if done.returncode == 0 else None

    head = git("rev-parse", "--short=7", "HEAD")
    if not head:
        return f"affordkb {getattr(affordkb, '__version__', 'unknown')}"
    if not git("status", "--porcelain", "--untracked-files=no"):
        return head
    try:  # the edit as bytes, in a form no user setting changes (external diff, textconv, colour, short hashes)
        diff = subprocess.run(["git", "-C", str(Path(affordkb.__file__).resolve().parent), "diff", "--binary",
                               "--full-index", "--no-ext-diff", "--no-textconv", "--no-color", "HEAD"],
                              capture_output=True, timeout=30, check=False).stdout
    except (OSError, subprocess.SubprocessError):
        diff = b""
    return f"{head}-dirty-{hashlib.sha256(diff).hexdigest()[:7]}"


# Package settings that configure the service and the recorder, not what a trial does.
NOT_TRIAL_SETTINGS = frozenset({"limits.json", "remote_store.json", "video.json"})


def data_files() -> list[Path]:
    """The files of knowledge, rules and settings a trial reads: the ontology, kb/ and rules/ of the project's
    root (AFFORDKB_HOME may put them outside the checkout) and the JSON settings shipped in the package."""
    from affordkb import paths

    root, package = paths.root(), Path(__file__).resolve().parents[1]
    found = [*root.glob("ontology/*.ttl"), *root.glob("kb/*.ttl"), *root.glob("kb/*.json"), *root.glob("rules/*.pl"),
             *(p for p in package.rglob("*.json") if p.name not in NOT_TRIAL_SETTINGS)]
    return sorted(p for p in found if p.is_file() and not p.name.startswith("."))


@lru_cache(maxsize=1)
def data_version() -> str:
    """A fingerprint of :func:`data_files` (names and contents), the row's "params": a threshold changed in
    kb/params.ttl, or a knowledge base in another AFFORDKB_HOME, makes rows of another experiment even at one
    commit."""
    from affordkb import paths

    root, package = paths.root(), Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    # Keyed by where a file comes from and its name there, not its path: where the root lies must not reorder
    # the files, and kb/x.json of the root is not the package's kb/x.json.
    named = {(f"package/{p.relative_to(package).as_posix()}" if p.is_relative_to(package)
              else f"root/{p.relative_to(root).as_posix()}"): p for p in data_files()}
    for name in sorted(named):
        h.update(f"{name}\0".encode())
        h.update(named[name].read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:12]


@lru_cache(maxsize=1)
def software_versions() -> dict[str, str]:
    """The versions of the project and of the simulator stack a row's physics comes from (the row's "versions")."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": sys.version.split()[0]}
    for dist in ("affordkb", "mujoco", "robosuite", "numpy"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "absent"
    return out


def provenance() -> dict:
    """What every row records of what made it: the code, the data files and the software versions."""
    return {"code": code_version(), "params": data_version(), "versions": software_versions()}


class MixedRows(ValueError):
    """OUT holds rows of another code version, data files or perception mode than the run would add."""


def _rows(n: int) -> str:
    return f"{n} row" if n == 1 else f"{n} rows"


def shown(v) -> str:
    """A provenance field as a report prints it: a string, or a dict's items sorted."""
    return ", ".join(f"{k} {x}" for k, x in sorted(v.items())) if isinstance(v, dict) else str(v)


def check_provenance(rows: list[dict], modes: Iterable[str]) -> None:
    """Refuse to add trials to OUT when its rows were made by another code version, other data files or other
    software versions (a mujoco release changes the physics), or in a perception mode this run does not ask for:
    the report covers every row in OUT, and such rows are not one experiment with the new ones. Rows from before
    a field was recorded count as another version."""
    modes = set(modes)
    problems = []
    for field, mine in provenance().items():
        other = Counter(shown(r.get(field) or "unrecorded") for r in rows if r.get(field) != mine)
        if other:
            named = "; ".join(sorted(other))
            problems.append(f"{_rows(sum(other.values()))} of {field} {named} (this run: {shown(mine)})")
    other_modes = Counter(r.get("perception", "oracle") for r in rows if r.get("perception", "oracle") not in modes)
    if other_modes:
        problems.append(", ".join(f"{_rows(n)} in {m} mode" for m, n in sorted(other_modes.items()))
                        + f" (this run: {', '.join(sorted(modes))})")
    if problems:
        raise MixedRows("the output folder holds rows of another experiment: " + "; ".join(problems)
                        + ". Use another --out, run every mode in one command, or pass --allow-mixed to add to them "
                          "(the report then names every version)")


def latest_rows(rows: list[dict]) -> list[dict]:
    """One row per trial and perception mode, the last written: a trial run again under other settings (a new
    contact fingerprint, or rows from before it was recorded) replaces the older row in a report. A row that also
    measured the holding force holds all an unmeasured row of the same settings does: that one never replaces it,
    unless the measured trial ended in an error."""
    last: dict[tuple, dict] = {}
    for r in rows:
        key = row_key(r)
        old = last.get(key[:6])
        if old is not None and _covers(old, key):
            continue
        last[key[:6]] = r
    return list(last.values())


def _covers(measured: dict, key: tuple) -> bool:
    """Whether ``measured`` (a row) holds all that a row of ``key`` without the holding measurement would."""
    return (bool(measured.get("measure_holding")) and not measured.get("error") and not key[6]
            and row_key(measured)[:6] == key[:6] and row_key(measured)[-1] == key[-1])


def recorded(rows: list[dict]) -> dict[tuple, dict]:
    """The rows by the trial key they answer: a measured row that did not fail answers its unmeasured trial too,
    so a run without ``--holding-force`` into an OUT of measured rows runs nothing again."""
    out = {row_key(r): r for r in rows}
    for r in rows:
        plain = (*row_key(r)[:6], False, row_key(r)[-1])
        if _covers(r, plain):
            out.setdefault(plain, r)
    return out


def row_key(row: dict) -> tuple:
    # Rows written before the perception mode and contact settings were recorded were oracle runs.
    return (row["task"], row["method"], row["trial"], row["seed"], tuple(row.get("disturb", ())),
            row.get("perception", "oracle"), bool(row.get("measure_holding", False)), row.get("contact", ""))


def load_results(out: Path) -> list[dict]:
    """The trials already recorded in OUT. A line cut short by a killed run is dropped from the file."""
    path = Path(out) / RESULTS
    if not path.exists():
        return []
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        data = data[: data.rfind(b"\n") + 1]
        path.write_bytes(data)  # keep appends line-aligned
    rows = []
    for n, line in enumerate(data.decode().splitlines(), 1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise ValueError(f"{path}:{n}: not a JSON line ({e.msg}); move the file away to start afresh") from e
    return rows


class ResultLog:
    """Appends one JSON line per trial and makes it durable before the next one is counted."""

    def __init__(self, out: Path) -> None:
        Path(out).mkdir(parents=True, exist_ok=True)
        self._f = open(Path(out) / RESULTS, "a", encoding="utf-8")  # noqa: SIM115 (kept open for the run)

    def append(self, row: dict) -> None:
        self._f.write(json.dumps(row, sort_keys=True) + "\n")
        self._f.flush()
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


# Each worker does small linear algebra (4x4 inverses, 3x3 fits) on one core: a multi-threaded BLAS
# spinning on two cores that other workers use too made a 4x4 inverse take milliseconds.
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit_threads() -> None:
    """One BLAS/OpenMP thread in this process and the processes it starts."""
    for v in THREAD_VARIABLES:
        os.environ[v] = "1"
    try:  # libraries already loaded in this process ignore the variables
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


# -- worker side --------------------------------------------------------------------------------------------------
_context = None


def _init_worker() -> None:
    # Each worker holds its own SWI-Prolog engine and models; loading them once per process, not per trial.
    os.environ.setdefault("MUJOCO_GL", "egl")
    limit_threads()
    global _context
    from affordkb.tasks.executor import WorkerContext

    _context = WorkerContext()
    limit_threads()  # again: the context loaded torch


def run_trial_in_worker(trial: Trial, videos: Videos | None = None) -> dict:
    """Runs one trial in this process; an exception becomes a failed trial that names it."""
    from affordkb.tasks.executor import error_row, run_trial

    if _context is None:
        _init_worker()
    try:
        row = run_trial(trial, _context, videos.recording(trial) if videos is not None else None)
    except Exception as e:  # a trial that breaks must not end the run; its row says what broke
        row = error_row(trial, e)
    if videos is not None:
        videos.finish(trial, failed=not row["success"])
    return row


# -- the run ------------------------------------------------------------------------------------------------------
def run(trials: list[Trial], out: Path, workers: int = 1, progress: bool = True,
        videos: Videos | None = None, engine: str = "local", address: str | None = None,
        allow_mixed: bool = False) -> list[dict]:
    """Runs the trials not yet in OUT and returns every row for them (old and new); `videos`: which of them keep
    a rollout video (None: none is rendered); `engine`: "local" (this machine's processes) or "ray" (actors on
    the Ray cluster at `address`, "auto" or HOST:PORT; None: a local Ray instance for the run).

    Raises MixedRows, before any trial runs, when OUT holds rows of another experiment (:func:`check_provenance`)
    and `allow_mixed` is not set."""
    rows = load_results(out)
    done = recorded(rows)
    todo = [t for t in trials if t.key not in done]
    if todo and not allow_mixed:
        check_provenance(rows, {t.perception for t in trials})
    log = ResultLog(out)
    bar = _progress(len(trials), len(trials) - len(todo), progress)
    try:
        if engine == "ray":
            from affordkb.tasks.ray_pool import run_ray

            run_ray(todo, workers, done, log, bar, videos, address, allow_mixed)
        elif workers <= 1:
            _init_worker()
            for t in todo:
                _record(run_trial_in_worker(t, videos), done, log, bar)
        else:
            _run_pool(todo, workers, done, log, bar, videos)
    finally:
        log.close()
        bar.close()
    return [done[t.key] for t in trials if t.key in done]


def _run_pool(todo: list[Trial], workers: int, done: dict, log: ResultLog, bar, videos: Videos | None) -> None:
    # spawn, not fork: a forked child would inherit the parent's Prolog and GL state.
    ctx = multiprocessing.get_context("spawn")
    limit_threads()
    queue, crashes = list(todo), {}
    while queue:
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker) as pool:
            running: dict = {}
            _feed(pool, queue, running, workers * 2, videos)
            try:
                while running:
                    finished, _ = wait(running, return_when=FIRST_COMPLETED)
                    for f in finished:
                        running.pop(f)
                        _record(f.result(), done, log, bar)
                    _feed(pool, queue, running, workers * 2, videos)
            except BrokenProcessPool:
                # A worker died in native code. Which of its trials did it is unknown, so all unfinished ones
                # go round again in a fresh pool; one that has now broken two pools is recorded as an error.
                from affordkb.tasks.executor import error_row

                lost = [t for f, t in running.items() if not f.done() or f.exception() is not None]
                print(f"affordkb run: a worker process died; {len(lost)} trials go to a fresh pool", file=sys.stderr)
                for t in lost:
                    crashes[t.key] = crashes.get(t.key, 0) + 1
                    if crashes[t.key] >= 2:
                        _record(error_row(t, RuntimeError("a worker process died twice while running it")),
                                done, log, bar)
                    else:
                        queue.insert(0, t)


def _feed(pool, queue: list[Trial], running: dict, depth: int, videos: Videos | None = None) -> None:
    """Keeps a few trials per worker in flight, no more, so a crash loses little."""
    while queue and len(running) < depth:
        t = queue.pop(0)
        running[pool.submit(run_trial_in_worker, t, videos)] = t


def _record(row: dict, done: dict, log: ResultLog, bar) -> None:
    key = row_key(row)
    if key in done:
        return
    done[key] = row
    log.append(row)
    bar.update(1)
    bar.set_postfix_str(f"{row['task']} {row['method']} #{row['trial']}: {'ok' if row['success'] else 'fail'}")


def _progress(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="trial", file=sys.stderr, disable=not enabled,
                dynamic_ncols=True, desc="trials")
