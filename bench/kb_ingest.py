"""Benchmark of the knowledge base: bulk scene loads, a control step's update + replan check, rule latency.

Run:  .venv/bin/python bench/kb_ingest.py [--triples 100000] [--steps 1000]

Figures printed:
  - bulk load of a scene of about N triples from an N-Triples file: SWI-Prolog's own rdf_db (rdf_load/2 in a
    swipl subprocess, timed inside Prolog: the baseline), the store alone, and store + Prolog mirror with
    validation on (triples/s, best of 2); the ratio store + mirror / SWI's rdf_load (target: 100,000 t/s or
    more, SWI's native speed, ratio >= 1); also the store + mirror load of the same triples already parsed;
  - one control step: a 10-triple update of the gripped object's risk edges, then replan_needed/2
    (p50/p99; target p50 under 1 ms), beside the engine's round trip for `true`;
  - grasp_part/3 and collision_free/2 on a 20-object scene (p50/p99; target grasp_part p50 under 0.2 ms),
    beside the engine's round trip for `true`, the floor every query pays.
Timings are wall-clock on whatever else the machine runs: compare figures of the same run.
"""

from __future__ import annotations

import argparse
import random
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

from rdflib import RDF, Literal

from affordkb.kb.engine import PrologEngine
from affordkb.kb.namespace import AKB
from affordkb.kb.store import Store
from affordkb.kb.terms import ntriples

CATEGORIES = [("Mug", ["Handle", "Body"]), ("Bottle", ["Body", "Neck"]), ("Knife", ["Handle", "Blade"]),
              ("Bowl", ["Body", "Rim"]), ("Box", []), ("Cup", ["Body", "Rim"])]


def scene(n_objects: int, rng: random.Random, gripped: int | None = 0, edges_per_object: int = 2):
    """Objects with parts, poses, masses and risk edges, as perception writes them."""
    out, objects = [], []
    for i in range(n_objects):
        cat, parts = CATEGORIES[i % len(CATEGORIES)]
        o = AKB[f"{cat.lower()}{i}"]
        objects.append(o)
        out += [(o, RDF.type, AKB[cat]), (o, AKB.confidence, Literal(rng.uniform(0.5, 1.0))),
                (o, AKB.mass, Literal(rng.uniform(0.05, 1.5))),
                (o, AKB.position, Literal(f"{rng.uniform(-.4, .4):.4f} {rng.uniform(-.4, .4):.4f} 0.8",
                                          datatype=AKB.Vector3))]
        for p in parts:
            part = AKB[f"{cat.lower()}{i}_{p.lower()}"]
            out += [(o, AKB.hasPart, part), (part, RDF.type, AKB[p])]
    for i, o in enumerate(objects):
        for k in range(edges_per_object):
            t = objects[(i + k + 1) % len(objects)]
            e = AKB[f"risk_{i}_{k}"]
            out += [(e, RDF.type, AKB.CollisionRisk), (e, AKB.source, o), (e, AKB.target, t),
                    (e, AKB.riskScore, Literal(rng.uniform(0, 0.5))), (e, AKB.time, Literal(0.0))]
    if gripped is not None:
        out += [(AKB.gripper, RDF.type, AKB.Gripper), (AKB.gripper, AKB.holds, objects[gripped])]
    return out, objects


def pct(xs: list[float], q: float) -> float:
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


SWI_LOAD = """
:- use_module(library(semweb/rdf_db)).
:- use_module(library(semweb/rdf_ntriples)).
main([File, Graph]) :-
    get_time(T0), rdf_load(File, [graph(Graph), format(ntriples), silent(true)]), get_time(T1),
    rdf_statistics(triples_by_graph(Graph, N)), S is T1 - T0, format("~w ~9f~n", [N, S]).
:- initialization(main, main).
"""


def swi_rdf_load(path: Path, reps: int = 2) -> tuple[int, float]:
    """(triples, best seconds) of SWI-Prolog's own rdf_load/2 of the file into a fresh rdf_db, timed in Prolog."""
    swipl = shutil.which("swipl")
    if swipl is None:
        raise SystemExit("swipl is not on PATH: the baseline needs SWI-Prolog")
    script = path.with_name("swi_load.pl")
    script.write_text(SWI_LOAD)
    best, n = float("inf"), 0
    for rep in range(reps):
        out = subprocess.run([swipl, str(script), str(path), f"bulk_{rep}"], capture_output=True, text=True,
                             check=True).stdout.split()
        n, best = int(out[0]), min(best, float(out[1]))
    return n, best


def bulk(engine: PrologEngine, n_triples: int) -> None:
    rng = random.Random(0)
    per_object = 17  # triples per object in scene(), on average
    triples, _ = scene(max(1, n_triples // per_object), rng)
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "bulk.nt"
        path.write_text(ntriples(triples))
        swi_n, swi_s = swi_rdf_load(path)
        if swi_n != len(triples):
            raise SystemExit(f"SWI-Prolog's rdf_load read {swi_n} triples of {len(triples)}")
        rows = []
        for label, eng in (("store alone", None), ("store + mirror", engine)):
            best_file = best_mem = float("inf")
            for rep in range(2):
                st = Store(engine=eng)
                t0 = time.perf_counter()
                st.load(f"bulk_file_{rep}", path=path, replace=True)
                best_file = min(best_file, time.perf_counter() - t0)
                t0 = time.perf_counter()
                st.replace(f"bulk_mem_{rep}", triples)
                best_mem = min(best_mem, time.perf_counter() - t0)
                if eng is not None:
                    st.drop(f"bulk_file_{rep}")
                    st.drop(f"bulk_mem_{rep}")
            rows.append((label, len(triples) / best_file, len(triples) / best_mem))
    swi = len(triples) / swi_s
    print(f"bulk load of {len(triples)} triples (best of 2; ours validated against the shapes):")
    print(f"  {'':34} {'from .nt file':>16} {'parsed triples':>16}")
    print(f"  {'SWI-Prolog rdf_load/2 (baseline)':34} {swi:12,.0f} t/s")
    for label, f, m in rows:
        print(f"  {label:34} {f:12,.0f} t/s {m:12,.0f} t/s")
    mirror = rows[1][1]
    print(f"  store + mirror / SWI rdf_load (file): {mirror / swi:.2f}  (target >= 1, and >= 100,000 t/s: "
          f"{'met' if mirror >= swi and mirror >= 100_000 else 'not met'})")


def control_step(engine: PrologEngine, steps: int) -> None:
    rng = random.Random(1)
    triples, objects = scene(20, rng, gripped=0, edges_per_object=0)
    st = Store(engine=engine)
    sid = "bench_step"
    held = objects[0]
    edges = [AKB[f"step_edge_{k}"] for k in range(5)]
    init = []
    for k, e in enumerate(edges):
        init += [(e, RDF.type, AKB.CollisionRisk), (e, AKB.source, held), (e, AKB.target, objects[k + 1]),
                 (e, AKB.riskScore, Literal(0.1)), (e, AKB.time, Literal(0.0))]
    st.replace(sid, triples + init)
    current = {e: (Literal(0.1), Literal(0.0)) for e in edges}
    upd, rep, total, floor = [], [], [], []
    fired = 0
    for step in range(1, steps + 1):
        t0 = time.perf_counter()
        with st.transaction(sid) as tx:
            for e in edges:
                old_r, old_t = current[e]
                new = (Literal(rng.uniform(0, 1.0)), Literal(step * 0.05))
                tx.remove((e, AKB.riskScore, old_r))
                tx.remove((e, AKB.time, old_t))
                tx.add((e, AKB.riskScore, new[0]))
                tx.add((e, AKB.time, new[1]))
                current[e] = new
        t1 = time.perf_counter()
        fired += bool(engine.query("replan_needed(O, R)", scene=sid, limit=1))
        t2 = time.perf_counter()
        engine.query("true", scene=sid)
        floor.append(time.perf_counter() - t2)
        upd.append(t1 - t0)
        rep.append(t2 - t1)
        total.append(t2 - t0)
    ms = 1e3
    print(f"control step on a 20-object scene ({steps} steps; 10 triples added + 10 removed, then replan_needed/2):")
    print(f"  update       p50 {pct(upd, .5) * ms:6.3f} ms  p99 {pct(upd, .99) * ms:6.3f} ms")
    print(f"  replan query p50 {pct(rep, .5) * ms:6.3f} ms  p99 {pct(rep, .99) * ms:6.3f} ms")
    print(f"  both         p50 {pct(total, .5) * ms:6.3f} ms  p99 {pct(total, .99) * ms:6.3f} ms  (target p50 < 1 ms: "
          f"{'met' if pct(total, .5) < 1e-3 else 'not met'})  replans triggered: {fired}")
    print(f"  `true` round trip, same steps: p50 {pct(floor, .5) * ms:6.3f} ms  p99 {pct(floor, .99) * ms:6.3f} ms")


def rule_latency(engine: PrologEngine, n: int) -> None:
    rng = random.Random(2)
    triples, objects = scene(20, rng)
    st = Store(engine=engine)
    st.replace("bench_rules", triples)
    names = [str(o).rsplit("#", 1)[1] for o in objects]
    goals = {
        "true (engine round trip)": lambda i: "true",
        "grasp_part/3": lambda i: f"grasp_part(pick_and_place, {names[i % len(names)]}, P)",
        "collision_free/2": lambda i: f"collision_free({names[i % len(names)]}, scene)",
    }
    print(f"rule latency on a 20-object scene ({n} calls each, through the engine thread):")
    for label, goal in goals.items():
        xs = []
        for i in range(n):
            t0 = time.perf_counter()
            engine.query(goal(i), scene="bench_rules")
            xs.append(time.perf_counter() - t0)
        target = ""
        if label == "grasp_part/3":
            target = f"  (target p50 < 0.2 ms: {'met' if pct(xs, .5) < 2e-4 else 'not met'})"
        print(f"  {label:26} p50 {pct(xs, .5) * 1e3:6.3f} ms  p99 {pct(xs, .99) * 1e3:6.3f} ms{target}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--triples", type=int, default=100_000)
    ap.add_argument("--steps", type=int, default=1000)
    args = ap.parse_args()
    print(f"command: .venv/bin/python bench/kb_ingest.py --triples {args.triples} --steps {args.steps}")
    engine = PrologEngine()
    bulk(engine, args.triples)
    control_step(engine, args.steps)
    rule_latency(engine, args.steps)


if __name__ == "__main__":
    main()
