"""The Prolog engine thread: every Prolog call in affordkb goes through it, fed by a queue; and, when asked for
(start_readers), a few reader threads that prove sandboxed goals only, side by side.

Writes (the mirror's transactions, plan facts, consults) and trusted goals stay on the one engine thread, in the
order they were submitted. Sandboxed goals cannot write (the allow-list refuses every predicate that does), so
they may run on reader threads of their own, each with its SWI-Prolog engine: rdf_db's transactions are isolated,
so a reader sees a write whole or not at all, and every write acknowledged before a goal was submitted.
"""

from __future__ import annotations

import atexit
import json
import queue
import threading
from collections.abc import Callable
from concurrent.futures import Future
from ctypes import byref, c_char_p, c_void_p
from dataclasses import dataclass
from typing import Any

from affordkb import paths
from affordkb.kb.errors import EngineBusy, KBError, QueryError
from affordkb.kb.terms import python_value

DEFAULT_TIME_LIMIT_S = 5.0
DEFAULT_INFERENCE_LIMIT = 50_000_000
DEFAULT_MAX_ANSWERS = 1000
# Sandboxed goals (from untrusted clients) also bound their memory: the longest text one concatenation
# (and all answers together) may hold, and the Prolog stacks.
DEFAULT_TEXT_LIMIT = 1_000_000
DEFAULT_STACK_LIMIT = 64 * 1024 * 1024


@dataclass
class Answers:
    """The answers to one goal: the variable names and one dict of Python values per answer."""

    variables: list[str]
    rows: list[dict[str, Any]]
    more: bool  # there were more answers than were asked for

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def __bool__(self) -> bool:
        return bool(self.rows)


class PrologEngine:
    """SWI-Prolog with affordkb's rules and knowledge loaded, served by one thread.

    pyswip keeps one global "query open" flag and SWI-Prolog engines belong to threads, so callers never
    touch Prolog themselves: they submit jobs, the engine thread runs them one at a time.
    """

    def __init__(self, load_kb: bool = True) -> None:
        self._jobs: queue.Queue[tuple[Callable[[], Any], Future] | None] = queue.Queue()
        self._reads: queue.SimpleQueue[tuple[Callable[[], Any], Future] | None] | None = None  # start_readers()
        self._readers: list[threading.Thread] = []
        self._admit = threading.Lock()  # a bounded submit counts the waiting jobs and queues its own as one step
        self._ready: Future = Future()
        self._closed = False
        self._thread = threading.Thread(target=self._serve, args=(load_kb,), name="prolog-engine", daemon=True)
        self._thread.start()
        self._ready.result()
        # Stop the engine thread before pyswip's exit handler cleans Prolog up, or SWI-Prolog warns
        # that it cannot stop a thread that still holds an engine.
        atexit.register(self.close)

    # ------------------------------------------------------------------ the thread
    def _serve(self, load_kb: bool) -> None:
        try:
            self._setup(load_kb)
        except BaseException as e:  # noqa: BLE001 - reported to the constructor
            self._ready.set_exception(e)
            return
        self._ready.set_result(True)
        self._run_jobs(self._jobs)

    def _run_jobs(self, jobs: queue.Queue | queue.SimpleQueue) -> None:
        while True:
            job = jobs.get()
            if job is None:
                self._c._lib.PL_thread_destroy_engine()
                return
            fn, fut = job
            if not fut.set_running_or_notify_cancel():
                continue
            try:
                fut.set_result(fn())
            except BaseException as e:  # noqa: BLE001 - handed to the caller
                fut.set_exception(e)

    def _serve_reads(self, ready: Future) -> None:
        if self._c.PL_thread_self() == -1 and self._c.PL_thread_attach_engine(None) == -1:
            ready.set_exception(KBError("cannot attach a SWI-Prolog engine to a reader thread"))
            return
        ready.set_result(True)
        assert self._reads is not None
        self._run_jobs(self._reads)

    def _setup(self, load_kb: bool) -> None:
        # Imported here so that SWI-Prolog is initialised on this thread.
        from pyswip import core

        self._c = core
        self._predicates: dict[tuple[str, str, int], Any] = {}
        # pyswip's exit handler runs PL_cleanup, which cannot stop SWI-Prolog's own helper threads (gc,
        # the alarm scheduler of call_with_time_limit/2) and warns. The process is ending: the OS frees it.
        atexit.unregister(core.cleanupProlog)
        if core.PL_thread_self() == -1 and core.PL_thread_attach_engine(None) == -1:
            raise KBError("cannot attach a SWI-Prolog engine to the engine thread")
        self._consult(paths.bridge_file())
        self._consult(paths.rules_loader())
        if load_kb:
            self._call_text("user", "load_kb", [], out=False)

    def _consult(self, file) -> None:
        self._call_text("user", "consult", [str(file)], out=False)

    def _call_text(self, module: str, name: str, args: list[str], out: bool = True) -> str | None:
        """Call module:name(Args..., Out) with text arguments; return Out's text."""
        c = self._c
        arity = len(args) + (1 if out else 0)
        # PL_get_chars(BUF_STACK) pushes its text on the thread's buffer stack, which no foreign frame pops:
        # without a mark and its release every answer's text stayed, about 0.5 KB a call.
        mark = c_void_p()
        c._lib.PL_mark_string_buffers(byref(mark))
        fid = c.PL_open_foreign_frame()
        try:
            refs = c.PL_new_term_refs(max(arity, 1))
            for i, a in enumerate(args):
                b = a.encode("utf-8")
                c.PL_put_chars(refs + i, c.PL_STRING | c.REP_UTF8, len(b), b)  # a length: NUL is data
            key = (module, name, arity)
            pred = self._predicates.get(key)
            if pred is None:  # a predicate handle stays valid for the process: look each up once
                pred = self._predicates[key] = c.PL_predicate(name.encode(), arity, module.encode())
            qid = c.PL_open_query(None, c.PL_Q_NODEBUG | c.PL_Q_CATCH_EXCEPTION, pred, refs)
            try:
                ok = c.PL_next_solution(qid)
                if not ok:
                    exc = c.PL_exception(qid)
                    if exc:
                        raise KBError(f"Prolog {module}:{name}/{arity} raised: {self._text_of(exc)}")
                    raise KBError(f"Prolog {module}:{name}/{arity} failed")
                if not out:
                    return None
                s = c_char_p()
                flags = c.CVT_ATOM | c.CVT_STRING | c.REP_UTF8 | c.BUF_STACK
                if not c._lib.PL_get_chars(refs + len(args), byref(s), flags):  # pyswip's wrapper costs ~10 us
                    raise KBError(f"Prolog {module}:{name}/{arity} returned a non-text answer")
                return s.value.decode("utf-8")
            finally:
                c.PL_cut_query(qid)
        finally:
            c.PL_discard_foreign_frame(fid)
            c._lib.PL_release_string_buffers_from_mark(mark)

    def _text_of(self, term) -> str:
        c = self._c
        s = c_char_p()
        flags = c.CVT_WRITEQ | c.REP_UTF8 | c.BUF_STACK
        return s.value.decode("utf-8") if c.PL_get_chars(term, byref(s), flags) else "<unprintable>"

    # ------------------------------------------------------------------ the callers' side
    def start_readers(self, n: int) -> None:
        """Prove sandboxed goals (submit_query(sandboxed=True)) on n threads of their own from now on, each with its
        own SWI-Prolog engine, so that goals from clients run side by side on several cores (ctypes lets go of
        Python's GIL while Prolog works). Idempotent past the first call: the readers started stay.

        Only sandboxed goals go there: they read (the allow-list refuses every write), while whatever changes
        the database or the rules stays on the engine thread, in order.
        """
        if n <= 0 or self._readers:
            return
        if self._closed:
            raise KBError("the Prolog engine is closed")
        self._reads = queue.SimpleQueue()
        for k in range(n):
            ready: Future = Future()
            t = threading.Thread(target=self._serve_reads, args=(ready,), name=f"prolog-reader-{k}", daemon=True)
            t.start()
            ready.result()
            self._readers.append(t)

    @property
    def readers(self) -> int:
        """How many reader threads prove sandboxed goals (0: the engine thread does)."""
        return len(self._readers)

    def submit(self, fn: Callable[[], Any], queue_max: int | None = None) -> Future:
        """Queue fn for the engine thread; a Future of its result.

        Args:
            queue_max: refuse (EngineBusy) when this many jobs already wait, so that a burst of slow goals from
                clients cannot make every caller wait behind it. None (internal callers: the store's writes
                through the mirror) is never refused.
        """
        return self._submit(self._jobs, fn, queue_max)

    def _submit(self, jobs: queue.Queue | queue.SimpleQueue, fn: Callable[[], Any], queue_max: int | None) -> Future:
        if self._closed:
            raise KBError("the Prolog engine is closed")
        fut: Future = Future()
        if queue_max is None:
            jobs.put((fn, fut))
            return fut
        with self._admit:
            waiting = jobs.qsize()
            if waiting >= queue_max:
                raise EngineBusy(waiting, queue_max)
            jobs.put((fn, fut))
        return fut

    def call_json(self, name: str, *args: str) -> dict[str, Any]:
        """Call akb_bridge:name(Args..., Json) on the engine thread; return the decoded JSON."""
        text = self.submit(lambda: self._call_text("akb_bridge", name, list(args))).result()
        return json.loads(text)

    def consult(self, file) -> None:
        """Consult a Prolog file (rules of your own) into `user`."""
        self.submit(lambda: self._consult(file)).result()

    def query(
        self,
        goal: str,
        scene: str | None = None,
        limit: int = DEFAULT_MAX_ANSWERS,
        time_limit: float = DEFAULT_TIME_LIMIT_S,
        inference_limit: int = DEFAULT_INFERENCE_LIMIT,
        sandboxed: bool = False,
        text_limit: int = DEFAULT_TEXT_LIMIT,
        stack_limit: int = DEFAULT_STACK_LIMIT,
    ) -> Answers:
        """Prove goal (Prolog text such as "grasp_part(pouring, mug0, P)") and return its answers.

        Args:
            goal: the goal, without the trailing full stop.
            scene: a scene id or graph IRI to scope the goal to; None sees every graph.
            limit: at most this many answers.
            time_limit: seconds before the goal is stopped.
            inference_limit: logical inferences before the goal is stopped.
            sandboxed: the goal comes from an untrusted client: run it under library(sandbox) in a module
                of its own (src/affordkb/kb/sandbox.pl), with text_limit and stack_limit bounding its
                memory. A refused goal raises QueryError of kind "refused" whose details say why.
            text_limit: (sandboxed) characters one concatenation, and all answers together, may hold.
            stack_limit: (sandboxed) bytes of Prolog stacks the goal may use.

        Raises:
            QueryError: the goal could not be read, called an unknown predicate, hit a limit, or was refused.
        """
        future = self.submit_query(goal, scene, limit, time_limit, inference_limit, sandboxed, text_limit, stack_limit)
        return self.answers(future.result())

    def submit_query(
        self,
        goal: str,
        scene: str | None = None,
        limit: int = DEFAULT_MAX_ANSWERS,
        time_limit: float = DEFAULT_TIME_LIMIT_S,
        inference_limit: int = DEFAULT_INFERENCE_LIMIT,
        sandboxed: bool = False,
        text_limit: int = DEFAULT_TEXT_LIMIT,
        stack_limit: int = DEFAULT_STACK_LIMIT,
        queue_max: int | None = None,
    ) -> Future:
        """query() without waiting: a Future of the reply text, for answers(). An asyncio caller awaits it with
        asyncio.wrap_future() and so holds no thread while Prolog works. queue_max: as for submit(), counted on the
        readers' queue when a sandboxed goal goes there (start_readers)."""
        from affordkb.kb.namespace import scene_graph_iri

        graph = str(scene_graph_iri(scene)) if scene else ""
        args = [goal, graph, str(int(limit)), repr(float(time_limit)), str(int(inference_limit))]
        if sandboxed:
            name, args = "py_safe_query", [*args, str(int(text_limit)), str(int(stack_limit))]
            if self._reads is not None:  # it cannot write: a reader proves it
                return self._submit(self._reads, lambda: self._call_text("akb_bridge", name, args), queue_max)
        else:
            name = "py_query"
        return self.submit(lambda: self._call_text("akb_bridge", name, args), queue_max)

    @staticmethod
    def answers(reply_text: str) -> Answers:
        """The Answers of a reply from submit_query(); QueryError if the goal failed to run, or if its answers
        cannot be read in Python (kind "resource_error": past the digit limit of int or nested too deeply)."""
        try:
            reply = json.loads(reply_text)
        except RecursionError:
            raise QueryError("resource_error", "an answer is nested too deeply to be read") from None
        except json.JSONDecodeError as e:  # no JSON
            raise QueryError("unreadable_answer", f"the engine's answer cannot be read: {e}") from None
        except ValueError as e:  # JSON, but an integer past Python's 4300 digits (sys.set_int_max_str_digits)
            raise QueryError("resource_error", f"the engine's answer cannot be read: {e}") from None
        if not reply["ok"]:
            err = reply["error"]
            details = {k: v for k, v in err.items() if k not in ("kind", "message")}
            raise QueryError(err["kind"], err["message"], **details)
        names = reply["vars"]
        try:
            rows = [dict(zip(names, map(python_value, row))) for row in reply["answers"]]
        except RecursionError:
            raise QueryError("resource_error", "an answer is nested too deeply to be read") from None
        return Answers(names, rows, reply["more"])

    def close(self) -> None:
        """Stop the engine thread and the readers (idempotent)."""
        self._closed = True
        for t in self._readers:
            if t.is_alive():
                self._reads.put(None)
        for t in self._readers:
            t.join(timeout=5)
        if self._thread.is_alive():
            self._jobs.put(None)
            self._thread.join(timeout=5)
        for jobs in (self._jobs, self._reads):
            while jobs is not None and not jobs.empty():  # jobs that came in as it closed: tell their callers
                job = jobs.get_nowait()
                if job is not None and not job[1].done():
                    job[1].set_exception(KBError("the Prolog engine is closed"))


_shared: PrologEngine | None = None
_shared_lock = threading.Lock()


def shared_engine() -> PrologEngine:
    """The process's engine (SWI-Prolog can be initialised only once per process)."""
    global _shared
    with _shared_lock:
        if _shared is None:
            _shared = PrologEngine()
        return _shared
