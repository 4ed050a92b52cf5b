"""Benchmark of the HTTP service on loopback: /query and /plan latency and throughput, and the server's memory.

Run:  .venv/bin/python bench/http_service.py [--queries 2000] [--plans 16] [--memory-requests 10000] [--no-plan]
      .venv/bin/python bench/http_service.py --workers 1,2 [--queries 2000] [--patches 1000]

It starts `affordkb serve` (in memory, one uvicorn process: the one Prolog engine thread serves every call) on a
free loopback port, loads examples/kitchen.ttl as a scene, and a built-in simulated scene ("mug") for /plan.
Clients are asyncio tasks of one process, each with its own keep-alive HTTP/1.1 connection.

Figures printed:
  - POST /scenes/{id}/query with grasp_part(pouring, mug0, P) at 1, 8 and 32 concurrent clients: p50/p99
    latency, requests/s, errors (target at 8 clients: p50 under 5 ms, p99 under 25 ms, no errors); then the
    same with the goal `true`, the floor every query pays;
  - POST /scenes/{id}/plan (task pouring, object mug0, method full) at 1, 8 and 32 clients: the same figures;
    plans of one scene share its simulator, so they queue;
  - the server's resident memory (RSS) before and after --memory-requests /query requests (target: flat).

With --workers 1,2 it measures the shared store instead (`oxigraph serve` on a temporary folder, a fresh one for
each configuration, and `affordkb serve --workers N --store-url`), beside the in-memory single process above, and
prints them side by side at 8 and 32 clients: the same /query (each one asks the store for the scene's version
first), and PATCH /scenes/{id} replacing one collision-risk score (a control step; each client its own scene, as
one robot has, so writes of different scenes run in parallel and those of one scene in order).
Client and server share this machine's cores, so the figures include the client's own cost.
"""

# ruff: noqa: E402
from __future__ import annotations

import argparse
import asyncio
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import psutil

ROOT = Path(__file__).resolve().parents[1]
GOAL = "grasp_part(pouring, mug0, P)"
FLOOR_GOAL = "true"  # what every query pays: HTTP, JSON, the sandbox's checks, the engine thread's round trip
CONCURRENCY = (1, 8, 32)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_server(port: int, log: Path, *args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.setdefault("MUJOCO_GL", "egl")
    proc = subprocess.Popen([sys.executable, "-m", "affordkb.cli", "serve", "--port", str(port), *args], cwd=ROOT,
                            env=env, stdout=open(log, "w"), stderr=subprocess.STDOUT)
    wait_health(proc, port, log, "affordkb serve")
    return proc


def wait_health(proc: subprocess.Popen, port: int, log: Path, what: str) -> None:
    """Until GET /health on the port answers 200 (2 minutes at most); a server that exits or never answers stops
    the bench with its log."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"{what} exited:\n{log.read_text()}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=2).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.2)
    proc.kill()
    raise SystemExit(f"{what} did not start:\n{log.read_text()}")


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")


async def load(url: str, path: str, body: dict, clients: int, total: int, method: str = "POST",
               bodies: Callable[[int, int], tuple[str, dict]] | None = None) -> tuple[list[float], int, float]:
    """`total` requests shared by `clients` concurrent clients; latencies (s), errors, wall time (s).

    Each client is one keep-alive HTTP/1.1 connection written by hand on asyncio streams (as wrk or ab do):
    httpx spends about 1.5 ms of CPU per request, as much as the server, on the same two cores. `bodies`, when
    given, makes the path and body of client k's j-th request (else every request is `path` with `body`).
    """
    host, port = url.removeprefix("http://").split(":")

    def http(path: str, body: dict) -> bytes:
        payload = json.dumps(body).encode()
        return (f"{method} {path} HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: application/json\r\n"
                f"Content-Length: {len(payload)}\r\n\r\n").encode() + payload

    request = http(path, body)
    latencies: list[float] = []
    errors = 0
    left = total

    async def client(k: int) -> None:
        nonlocal left, errors
        reader, writer = await asyncio.open_connection(host, int(port))
        j = 0
        try:
            while left > 0:
                left -= 1
                t0 = time.perf_counter()
                writer.write(request if bodies is None else http(*bodies(k, j)))
                j += 1
                head = await reader.readuntil(b"\r\n\r\n")
                length = next(int(line.split(b":")[1]) for line in head.split(b"\r\n")
                              if line.lower().startswith(b"content-length:"))
                await reader.readexactly(length)
                latencies.append(time.perf_counter() - t0)
                errors += not head.startswith(b"HTTP/1.1 200")
        finally:
            writer.close()

    t0 = time.perf_counter()
    await asyncio.gather(*(client(k) for k in range(clients)))
    return latencies, errors, time.perf_counter() - t0


def cpu(p: psutil.Process) -> float:
    t = p.cpu_times()
    return t.user + t.system


def measured(server: psutil.Process, label: str, clients: int, url: str, path: str, body: dict, total: int) -> None:
    """Run one load and print its figures, with the CPU time the server and this client spent per request
    (the machine's cores are shared, so the CPU cost tells what the latency alone cannot)."""
    s0, c0 = cpu(server), cpu(psutil.Process())
    lat, errors, wall = asyncio.run(load(url, path, body, clients, total))
    s1, c1 = cpu(server), cpu(psutil.Process())
    n = len(lat)
    print(f"  {label:6} {clients:3d} clients  {n:6d} requests  p50 {pct(lat, .5) * 1e3:8.2f} ms  "
          f"p99 {pct(lat, .99) * 1e3:8.2f} ms  {n / wall:8.1f} req/s  errors {errors}  "
          f"CPU/request: server {(s1 - s0) / n * 1e3:6.2f} ms, client {(c1 - c0) / n * 1e3:6.2f} ms")


SHARED_CLIENTS = (8, 32)
EDGE = "https://w3id.org/affordkb#risk_bottle0_mug0"  # examples/kitchen.ttl's edge, riskScore 0.12e0
RISK = "https://w3id.org/affordkb#riskScore"


def score(j: int) -> str:
    """The j-th risk score a client writes (0.12 first, as the file has it); consecutive ones differ."""
    value = "0.12e0" if j < 0 else f"{0.2 + (j % 50) / 100:.2f}"  # the file's own lexical form first
    return f"<{EDGE}> <{RISK}> \"{value}\"^^<http://www.w3.org/2001/XMLSchema#double> .\n"


def start_store(folder: Path) -> tuple[subprocess.Popen, str]:
    """`oxigraph serve` on a free loopback port over `folder`; the process and its URL."""
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    binary = Path(sys.executable).with_name("oxigraph")
    proc = subprocess.Popen([str(binary), "serve", "--location", str(folder), "--bind", f"127.0.0.1:{port}"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            if httpx.post(url + "/query", content="ASK {}", headers={"Content-Type": "application/sparql-query"},
                          timeout=1).status_code == 200:
                return proc, url
        except httpx.TransportError:
            time.sleep(0.1)
    proc.kill()
    raise SystemExit("oxigraph serve did not start (pip install oxigraph==0.5.13, the api extra)")


def settle(server: psutil.Process, workers: int) -> None:
    """Wait until every worker process is up and idle (each loads Prolog and the knowledge graphs first)."""
    deadline = time.monotonic() + 180
    while time.monotonic() < deadline:
        try:
            procs = [p for p in server.children(recursive=True) if "spawn_main" in " ".join(p.cmdline())] or [server]
            if len(procs) == (workers if workers > 1 else 1):
                t0 = [p.cpu_times().user for p in procs]
                time.sleep(0.5)
                if all(p.cpu_times().user - t < 0.05 for p, t in zip(procs, t0)):
                    return
        except psutil.Error:  # a process went while we looked: look again
            pass
        time.sleep(0.2)
    raise SystemExit(f"the {workers} workers did not settle")


def tree_cpu(*procs: psutil.Process) -> float:
    """CPU seconds of the processes and their children (the service's workers, the store)."""
    return sum(cpu(p) + sum(cpu(c) for c in p.children(recursive=True)) for p in procs)


def shared_config(label: str, args, workers: int | None, folder: Path) -> dict:
    """Start one configuration (workers None: in memory, one process), load its scenes, measure; its figures."""
    store = None
    extra: list[str] = []
    if workers is not None:
        store, store_url = start_store(folder / f"store-{workers}")
        extra = ["--store-url", store_url, "--workers", str(workers)]
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    proc = start_server(port, folder / f"serve-{label}.log", *extra)
    server = psutil.Process(proc.pid)
    db = psutil.Process(store.pid) if store is not None else None

    def used() -> tuple[float, float]:  # CPU seconds so far: the service (every worker), the store
        return tree_cpu(server), (cpu(db) if db is not None else 0.0)
    out: dict = {}
    try:
        settle(server, workers or 1)
        kitchen = (ROOT / "examples" / "kitchen.ttl").read_bytes()
        with httpx.Client(base_url=url, timeout=600) as c:
            for sid in ["kitchen", *(f"robot{n}-{k}" for n in SHARED_CLIENTS for k in range(n))]:
                c.post("/scenes", params={"id": sid}, content=kitchen,
                       headers={"Content-Type": "text/turtle"}).raise_for_status()
        asyncio.run(load(url, "/scenes/kitchen/query", {"goal": GOAL}, 32, 2000))  # warm up: every worker's mirror
        for n in SHARED_CLIENTS:
            c0 = used()
            lat, errors, wall = asyncio.run(load(url, "/scenes/kitchen/query", {"goal": GOAL}, n, args.queries))
            out["query", n] = (lat, errors, wall, *((b - a) / len(lat) for a, b in zip(c0, used())))
        for n in SHARED_CLIENTS:
            last = {k: -1 for k in range(n)}  # each client's scene holds the score it wrote last

            def step(k: int, j: int, last=last, n=n) -> tuple[str, dict]:
                body = {"remove": score(last[k]), "add": score(j), "format": "nt"}
                last[k] = j
                return f"/scenes/robot{n}-{k}", body

            c0 = used()
            lat, errors, wall = asyncio.run(load(url, "", {}, n, args.patches, "PATCH", step))
            out["patch", n] = (lat, errors, wall, *((b - a) / len(lat) for a, b in zip(c0, used())))
    finally:
        proc.terminate()
        proc.wait(timeout=60)
        if store is not None:
            store.terminate()
            store.wait(timeout=30)
    return out


def shared_main(args) -> None:
    """--workers 1,2: the in-memory single process and the shared store with each number of workers, side by side."""
    import tempfile

    counts = [int(w) for w in args.workers.split(",")]
    print(f"command: .venv/bin/python bench/http_service.py --workers {args.workers} --queries {args.queries} "
          f"--patches {args.patches}")
    print(f"machine: {os.cpu_count()} cores shared by the clients, the workers and oxigraph serve")
    configs = [("memory, 1 process", None)] + [(f"shared, {w} worker{'s' if w > 1 else ''}", w) for w in counts]
    with tempfile.TemporaryDirectory(prefix="bench-http-") as tmp:
        figures = {label: shared_config(label.split(",")[0] + str(w or 0), args, w, Path(tmp)) for label, w in configs}
    heads = "".join(f" | {label:>36s}" for label, _ in configs)
    for kind, what in (("query", f"POST /scenes/kitchen/query {{'goal': {GOAL!r}}}"),
                       ("patch", "PATCH /scenes/robotK (one riskScore replaced; client K writes scene robotK)")):
        print(f"{what}:\n  req/s, p50 / p99 ms, errors, CPU ms per request: service + store")
        print(f"  clients{heads}")
        for n in SHARED_CLIENTS:
            cells = []
            for label, _ in configs:
                lat, errors, wall, svc, db = figures[label][kind, n]
                cells.append(f"{len(lat) / wall:4.0f}/s {pct(lat, .5) * 1e3:5.1f} /{pct(lat, .99) * 1e3:6.1f} "
                             f"e{errors} {svc * 1e3:4.2f}+{db * 1e3:4.2f}")
            print(f"  {n:7d}" + "".join(f" | {c:>36s}" for c in cells))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--queries", type=int, default=2000, help="/query requests per concurrency level")
    ap.add_argument("--plans", type=int, default=16, help="/plan requests per concurrency level (at least the clients)")
    ap.add_argument("--memory-requests", type=int, default=10_000, help="/query requests between the memory readings")
    ap.add_argument("--no-plan", action="store_true", help="skip /plan (it needs the sim extra)")
    ap.add_argument("--workers", metavar="N,M", help="compare the shared store with these numbers of worker processes "
                    "(e.g. 1,2) and the in-memory single process, at 8 and 32 clients")
    ap.add_argument("--patches", type=int, default=1000, help="with --workers: PATCH requests per concurrency level")
    args = ap.parse_args()
    if args.workers:
        shared_main(args)
        return
    print(f"command: .venv/bin/python bench/http_service.py --queries {args.queries} --plans {args.plans} "
          f"--memory-requests {args.memory_requests}{' --no-plan' if args.no_plan else ''}")
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    proc = start_server(port, Path(os.environ.get("TMPDIR", "/tmp")) / f"bench-http-{port}.log")
    server = psutil.Process(proc.pid)
    try:
        with httpx.Client(base_url=url, timeout=600) as c:
            r = c.post("/scenes", params={"id": "kitchen"}, content=(ROOT / "examples" / "kitchen.ttl").read_bytes(),
                       headers={"Content-Type": "text/turtle"})
            r.raise_for_status()
            if not args.no_plan:
                t0 = time.perf_counter()
                c.post("/scenes", params={"id": "mug"}, json={"builtin": "mug", "seed": 0}).raise_for_status()
                print(f"built-in scene 'mug' simulated and perceived in {time.perf_counter() - t0:.1f} s")
        body = {"goal": GOAL}
        asyncio.run(load(url, "/scenes/kitchen/query", body, 4, 500))  # warm up
        for goal in (GOAL, FLOOR_GOAL):
            print(f"POST /scenes/kitchen/query {{'goal': {goal!r}}} on loopback:")
            for n in CONCURRENCY:
                measured(server, "query", n, url, "/scenes/kitchen/query", {"goal": goal}, args.queries)
        if not args.no_plan:
            plan = {"task": "pouring", "object": "mug0", "method": "full"}
            asyncio.run(load(url, "/scenes/mug/plan", plan, 1, 2))  # warm up
            print(f"POST /scenes/mug/plan {plan}:")
            for n in CONCURRENCY:
                measured(server, "plan", n, url, "/scenes/mug/plan", plan, max(args.plans, n))
        rss0 = server.memory_info().rss
        lat, errors, wall = asyncio.run(load(url, "/scenes/kitchen/query", body, 8, args.memory_requests))
        rss1 = server.memory_info().rss
        lat2, errors2, wall2 = asyncio.run(load(url, "/scenes/kitchen/query", body, 8, args.memory_requests))
        rss2 = server.memory_info().rss
        print(f"server memory (RSS): {rss0 / 2**20:.1f} MiB before, {rss1 / 2**20:.1f} MiB after "
              f"{args.memory_requests} /query requests, {rss2 / 2**20:.1f} MiB after {2 * args.memory_requests} "
              f"(errors {errors + errors2})")
    finally:
        proc.terminate()
        proc.wait(timeout=30)


if __name__ == "__main__":
    main()
