"""Benchmark: affordkb's HTTP service beside SWI-Prolog's own multi-threaded HTTP server, measured with wrk.

Run:  .venv/bin/python bench/http_vs_swi.py [--duration 10] [--rounds 3] [--connections 8,32]
                                             [--baseline-root DIR] [--mixed-duration 20] [--no-mixed]

Needs wrk (apt-get install -y wrk). It starts, on free loopback ports:
  - the anchor: SWI-Prolog's library(http/thread_httpd) with 2 workers, answering POST /scenes/kitchen/query over
    the same akb_bridge:py_safe_query/8 and rules (bench/anchors/swi_http_anchor.pl, a copy of
    /work/shared/anchors/swi_http_anchor.pl; run from this checkout, so it uses this checkout's bridge and rules);
  - `affordkb serve` of this checkout (in memory, one process), with examples/kitchen.ttl as scene "kitchen";
  - with --baseline-root DIR, `affordkb serve` of another checkout as well (e.g. a worktree of main:
    `git worktree add --detach /tmp/base main`), for a before/after pair in the same run.
Then, for each number of connections, wrk (one thread, bench/anchors/post_grasp_part.lua: the goal
grasp_part(pouring, mug0, P)) runs against each server in turn, --rounds times, the order rotated each round.

Figures printed: per server and connections, the median over the rounds of req/s, p50 and p99 latency (wrk's),
non-2xx and socket errors, the server's CPU ms per request; and each round's ratio of req/s to the anchor's
(the machine's cores are shared with wrk and whatever else runs: compare the ratios, not the absolute figures).
Then the resident memory (RSS) of each server after its queries.

Then (not with --no-mixed) a mixed load for affordkb alone: 20 scenes (copies of examples/kitchen.ttl), several
goals, 10 % writes interleaved (PATCH /scenes/{id} replacing the risk score of one edge, a control step), at
8 and 32 connections: req/s, p50, p99 of all requests, the reads and writes sent, the non-2xx responses; and, after
it, that every scene holds exactly one risk score for that edge (no write lost or half done).
"""

# ruff: noqa: E402
from __future__ import annotations

import argparse
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import httpx
import psutil

from http_service import free_port, wait_health  # bench/, beside this script

ROOT = Path(__file__).resolve().parents[1]
ANCHOR = ROOT / "bench" / "anchors" / "swi_http_anchor.pl"
LUA = ROOT / "bench" / "anchors" / "post_grasp_part.lua"
QUERY_PATH = "/scenes/kitchen/query"
MIXED_GOALS = ("grasp_part(pouring, mug0, P)", "forbidden_part(cutting, knife0, P)", "replan_needed(O, R)",
               "collision_risk(bottle0, T, R)", "has_part(bottle0, P)", "grasp_part(cutting, knife0, P)")
MIXED_SCENES = 20
WRITE_SHARE = 0.10
EDGE = "https://w3id.org/affordkb#risk_bottle0_mug0"  # examples/kitchen.ttl's edge, riskScore 0.12e0
RISK = "https://w3id.org/affordkb#riskScore"
DOUBLE = "http://www.w3.org/2001/XMLSchema#double"
SCORES = [f"0.{20 + k}e0" for k in range(10)]  # the values the writes cycle through


class Server:
    def __init__(self, label: str, argv: list[str], cwd: Path, env: dict[str, str], tmp: Path) -> None:
        self.label, self.port = label, free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        log = tmp / f"{label.replace(' ', '_')}.log"
        self.proc = subprocess.Popen([a.replace("PORT", str(self.port)) for a in argv], cwd=cwd, env=env,
                                     stdout=open(log, "w"), stderr=subprocess.STDOUT)
        wait_health(self.proc, self.port, log, label)
        self.ps = psutil.Process(self.proc.pid)

    def cpu(self) -> float:
        t = self.ps.cpu_times()
        return t.user + t.system

    def rss_mib(self) -> float:
        return self.ps.memory_info().rss / 2**20

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def anchor(root: Path, tmp: Path) -> Server:
    return Server("SWI thread_httpd x2", ["swipl", str(ANCHOR), "PORT", "2"], root, dict(os.environ), tmp)


def affordkb(label: str, root: Path, tmp: Path) -> Server:
    env = dict(os.environ, PYTHONPATH=str(root / "src"), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    s = Server(label, [sys.executable, "-m", "affordkb.cli", "serve", "--port", "PORT"], root, env, tmp)
    kitchen = (ROOT / "examples" / "kitchen.ttl").read_bytes()
    with httpx.Client(base_url=s.url, timeout=120) as c:
        c.post("/scenes", params={"id": "kitchen"}, content=kitchen,
               headers={"Content-Type": "text/turtle"}).raise_for_status()
    return s


def check_answer(s: Server) -> None:
    r = httpx.post(s.url + QUERY_PATH, json={"goal": "grasp_part(pouring, mug0, P)"}, timeout=10)
    if r.status_code != 200 or "mug0_handle" not in r.text:
        raise SystemExit(f"{s.label} answered {r.status_code} {r.text[:300]}")


_UNITS = {"us": 1e-3, "ms": 1.0, "s": 1e3, "m": 6e4}


def _ms(text: str) -> float:
    m = re.fullmatch(r"([\d.]+)(us|ms|s|m)", text)
    return float(m.group(1)) * _UNITS[m.group(2)] if m else float("nan")


def wrk(url: str, script: Path, connections: int, seconds: float) -> dict:
    """One wrk run (one thread); its req/s, p50 and p99 (ms), non-2xx and socket errors, and its text."""
    out = subprocess.run(["wrk", "-t1", f"-c{connections}", f"-d{seconds:g}s", "--latency", "-s", str(script), url],
                         capture_output=True, text=True, check=True).stdout
    lat = dict(re.findall(r"^\s+(50|99)%\s+(\S+)$", out, re.M))
    rps = re.search(r"Requests/sec:\s+([\d.]+)", out)
    non2xx = re.search(r"Non-2xx or 3xx responses:\s+(\d+)", out)
    sock = re.search(r"Socket errors: connect (\d+), read (\d+), write (\d+), timeout (\d+)", out)
    return {"rps": float(rps.group(1)) if rps else 0.0, "p50": _ms(lat.get("50", "")), "p99": _ms(lat.get("99", "")),
            "non2xx": int(non2xx.group(1)) if non2xx else 0, "sockerr": sum(map(int, sock.groups())) if sock else 0,
            "requests": int(m.group(1)) if (m := re.search(r"(\d+) requests in", out)) else 0, "text": out}


def measure(s: Server, script: Path, path: str, connections: int, seconds: float) -> dict:
    wrk(s.url + path, script, connections, 1.0)  # warm up: connections, caches
    c0 = s.cpu()
    r = wrk(s.url + path, script, connections, seconds)
    r["cpu_ms"] = (s.cpu() - c0) / max(r["requests"], 1) * 1e3
    return r


def mixed_lua(goals: tuple[str, ...], scenes: int, write_share: float, seed: int = 17) -> str:
    """A wrk script: each request a goal on a random scene, or (write_share of them) a PATCH of its risk score that
    removes every value the writes use and adds one, so that writes land valid in any order."""
    import json

    def triple(v: str) -> str:
        return f'<{EDGE}> <{RISK}> "{v}"^^<{DOUBLE}> .\n'

    goal_bodies = [json.dumps({"goal": g}) for g in goals]
    patch_bodies = [json.dumps({"remove": "".join(triple(w) for w in ["0.12e0", *SCORES] if w != v),
                                "add": triple(v), "format": "nt"}) for v in SCORES]

    def lua_list(xs: list[str]) -> str:
        return "{" + ", ".join(f"[==[{x}]==]" for x in xs) + "}"

    return f"""
local goals = {lua_list(goal_bodies)}
local patches = {lua_list(patch_bodies)}
local headers = {{["Content-Type"] = "application/json"}}
local threads = {{}}
function setup(thread) table.insert(threads, thread) end
function init(args) math.randomseed({seed}); reads = 0; writes = 0; bad = 0 end
function request()
  local path = string.format("/scenes/scene%02d", math.random(0, {scenes - 1}))
  if math.random() < {write_share} then
    writes = writes + 1
    return wrk.format("PATCH", path, headers, patches[math.random(#patches)])
  end
  reads = reads + 1
  return wrk.format("POST", path .. "/query", headers, goals[math.random(#goals)])
end
function response(status, headers, body) if status ~= 200 then bad = bad + 1 end end
function done(summary, latency, requests)
  local r, w, b = 0, 0, 0
  for _, t in ipairs(threads) do r = r + t:get("reads"); w = w + t:get("writes"); b = b + t:get("bad") end
  io.write(string.format("MIXED reads %d writes %d bad %d\\n", r, w, b))
end
"""


def mixed(s: Server, tmp: Path, connections: list[int], seconds: float) -> None:
    kitchen = (ROOT / "examples" / "kitchen.ttl").read_bytes()
    with httpx.Client(base_url=s.url, timeout=120) as c:
        for k in range(MIXED_SCENES):
            c.post("/scenes", params={"id": f"scene{k:02d}"}, content=kitchen,
                   headers={"Content-Type": "text/turtle"}).raise_for_status()
    script = tmp / "mixed.lua"
    script.write_text(mixed_lua(MIXED_GOALS, MIXED_SCENES, WRITE_SHARE))
    print(f"\nmixed load, {s.label} alone: {MIXED_SCENES} scenes, goals {', '.join(MIXED_GOALS)}; "
          f"{WRITE_SHARE:.0%} PATCH /scenes/{{id}} (one riskScore replaced)")
    print(f"  {'conns':>5} {'req/s':>8} {'p50 ms':>7} {'p99 ms':>7} {'reads':>7} {'writes':>6} {'non-2xx':>7} "
          f"{'sock err':>8} {'CPU ms/req':>10}")
    for n in connections:
        r = measure(s, script, "/", n, seconds)
        m = re.search(r"MIXED reads (\d+) writes (\d+) bad (\d+)", r["text"])
        reads, writes, bad = (int(x) for x in m.groups()) if m else (0, 0, -1)
        print(f"  {n:5d} {r['rps']:8.0f} {r['p50']:7.2f} {r['p99']:7.2f} {reads:7d} {writes:6d} {bad:7d} "
              f"{r['sockerr']:8d} {r['cpu_ms']:10.2f}")
    goal = f"findall(S, triple('{EDGE}', '{RISK}', S), Ss)"
    wrong = []
    with httpx.Client(base_url=s.url, timeout=30) as c:
        for k in range(MIXED_SCENES):
            r = c.post(f"/scenes/scene{k:02d}/query", json={"goal": goal}).json()
            if len(r["answers"][0]["Ss"]) != 1:
                wrong.append(f"scene{k:02d}: {r['answers'][0]['Ss']}")
    print("  after it: every scene holds one riskScore for the edge" if not wrong
          else f"  after it: scenes with other than one riskScore: {wrong}")
    print(f"  resident memory after the mixed load: {s.rss_mib():.0f} MiB")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=10, help="seconds of each wrk run (default 10)")
    ap.add_argument("--rounds", type=int, default=3, help="runs per server and connections, interleaved (default 3)")
    ap.add_argument("--connections", default="8,32", help="comma-separated (default 8,32)")
    ap.add_argument("--baseline-root", metavar="DIR", help="also run `affordkb serve` of this checkout (before/after)")
    ap.add_argument("--mixed-duration", type=float, default=15, help="seconds of each mixed-load run (default 15)")
    ap.add_argument("--no-mixed", action="store_true", help="skip the mixed load")
    args = ap.parse_args()
    if shutil.which("wrk") is None:
        raise SystemExit("bench/http_vs_swi.py needs wrk, which is not installed: apt-get install -y wrk (Debian, "
                         "Ubuntu), brew install wrk (macOS), or build it from https://github.com/wg/wrk")
    if shutil.which("swipl") is None:
        raise SystemExit("bench/http_vs_swi.py needs swipl (SWI-Prolog) for the anchor: apt-get install -y "
                         "swi-prolog-nox")
    conns = [int(c) for c in args.connections.split(",")]
    print(f"command: .venv/bin/python bench/http_vs_swi.py --duration {args.duration:g} --rounds {args.rounds} "
          f"--connections {args.connections}" + (f" --baseline-root {args.baseline_root}" if args.baseline_root else "")
          + (" --no-mixed" if args.no_mixed else f" --mixed-duration {args.mixed_duration:g}"))
    print(f"machine: {os.cpu_count()} cores, shared by wrk, the servers (one measured at a time) and whatever else "
          f"runs (load average now {os.getloadavg()[0]:.2f})")
    with tempfile.TemporaryDirectory(prefix="bench-vs-swi-") as t:
        tmp = Path(t)
        servers: list[Server] = []
        try:
            servers.append(anchor(ROOT, tmp))
            servers.append(affordkb("affordkb (this checkout)", ROOT, tmp))
            if args.baseline_root:
                servers.append(affordkb("affordkb (baseline)", Path(args.baseline_root).resolve(), tmp))
            for s in servers:
                check_answer(s)
            rss_before = {s.label: s.rss_mib() for s in servers}
            results: dict[tuple[str, int], list[dict]] = {}
            for rnd in range(args.rounds):
                order = servers[rnd % len(servers):] + servers[:rnd % len(servers)]
                for n in conns:
                    for s in order:
                        results.setdefault((s.label, n), []).append(measure(s, LUA, QUERY_PATH, n, args.duration))
            print(f"\nPOST {QUERY_PATH} {{'goal': 'grasp_part(pouring, mug0, P)'}} (wrk -t1, {args.duration:g} s, "
                  f"median of {args.rounds} interleaved rounds):")
            print(f"  {'server':26} {'conns':>5} {'req/s':>8} {'p50 ms':>7} {'p99 ms':>7} {'non-2xx':>7} "
                  f"{'sock err':>8} {'CPU ms/req':>10}  req/s / anchor's, each round")
            for n in conns:
                base = [r["rps"] for r in results[servers[0].label, n]]
                for s in servers:
                    rs = results[s.label, n]

                    def med(k: str, rs=rs) -> float:
                        return statistics.median(r[k] for r in rs)
                    ratios = [r["rps"] / b if b else float("nan") for r, b in zip(rs, base)]
                    shown = "" if s is servers[0] else (f"{statistics.median(ratios):.2f}x  ("
                                                        + ", ".join(f"{x:.2f}" for x in ratios) + ")")
                    print(f"  {s.label:26} {n:5d} {med('rps'):8.0f} {med('p50'):7.2f} {med('p99'):7.2f} "
                          f"{sum(r['non2xx'] for r in rs):7d} {sum(r['sockerr'] for r in rs):8d} "
                          f"{med('cpu_ms'):10.2f}  {shown}")
            print("\nresident memory (RSS), before and after the queries:")
            for s in servers:
                print(f"  {s.label:26} {rss_before[s.label]:6.0f} MiB -> {s.rss_mib():6.0f} MiB")
            if not args.no_mixed:
                mixed(servers[1], tmp, conns, args.mixed_duration)
        finally:
            for s in servers:
                s.stop()


if __name__ == "__main__":
    main()
