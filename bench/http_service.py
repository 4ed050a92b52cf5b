"""Benchmark of the HTTP service on loopback: /query and /plan latency and throughput, and the server's memory.

Run:  .venv/bin/python bench/http_service.py [--queries 2000] [--plans 16] [--memory-requests 10000] [--no-plan]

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


def start_server(port: int, log: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src") + os.pathsep + os.environ.get("PYTHONPATH", ""))
    env.setdefault("MUJOCO_GL", "egl")
    proc = subprocess.Popen([sys.executable, "-m", "affordkb.cli", "serve", "--port", str(port)], cwd=ROOT, env=env,
                            stdout=open(log, "w"), stderr=subprocess.STDOUT)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise SystemExit(f"affordkb serve exited:\n{log.read_text()}")
        try:
            if httpx.get(f"http://127.0.0.1:{port}/health", timeout=1).status_code == 200:
                return proc
        except httpx.TransportError:
            time.sleep(0.2)
    proc.kill()
    raise SystemExit(f"affordkb serve did not start:\n{log.read_text()}")


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else float("nan")


async def load(url: str, path: str, body: dict, clients: int, total: int) -> tuple[list[float], int, float]:
    """`total` POSTs shared by `clients` concurrent clients; latencies (s), errors, wall time (s).

    Each client is one keep-alive HTTP/1.1 connection written by hand on asyncio streams (as wrk or ab do):
    httpx spends about 1.5 ms of CPU per request, as much as the server, on the same two cores.
    """
    host, port = url.removeprefix("http://").split(":")
    payload = json.dumps(body).encode()
    request = (f"POST {path} HTTP/1.1\r\nHost: {host}:{port}\r\nContent-Type: application/json\r\n"
               f"Content-Length: {len(payload)}\r\n\r\n").encode() + payload
    latencies: list[float] = []
    errors = 0
    left = total

    async def client() -> None:
        nonlocal left, errors
        reader, writer = await asyncio.open_connection(host, int(port))
        try:
            while left > 0:
                left -= 1
                t0 = time.perf_counter()
                writer.write(request)
                head = await reader.readuntil(b"\r\n\r\n")
                length = next(int(line.split(b":")[1]) for line in head.split(b"\r\n")
                              if line.lower().startswith(b"content-length:"))
                await reader.readexactly(length)
                latencies.append(time.perf_counter() - t0)
                errors += not head.startswith(b"HTTP/1.1 200")
        finally:
            writer.close()

    t0 = time.perf_counter()
    await asyncio.gather(*(client() for _ in range(clients)))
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--queries", type=int, default=2000, help="/query requests per concurrency level")
    ap.add_argument("--plans", type=int, default=16, help="/plan requests per concurrency level (at least the clients)")
    ap.add_argument("--memory-requests", type=int, default=10_000, help="/query requests between the memory readings")
    ap.add_argument("--no-plan", action="store_true", help="skip /plan (it needs the sim extra)")
    args = ap.parse_args()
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
