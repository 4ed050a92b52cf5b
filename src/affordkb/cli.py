"""The `affordkb` command."""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
import traceback
from collections import Counter
from pathlib import Path

from affordkb import __version__, paths

EXAMPLE_SCENE = "examples/kitchen.ttl"


class CLIError(Exception):
    """A user-facing error: printed without a traceback, exit status 2."""


USER_ERROR, INTERNAL_ERROR = 2, 3  # exit statuses: the user can fix the first; the second is our bug
PERCEPTION_HELP = ("perceived (default): noisy depth and masks, plans on the perceived geometry, poses from the "
                   "tracker, 'held' from the gripper; the simulator's state is never read. oracle: all from the "
                   "simulator, for ablations")


# ---------------------------------------------------------------------- helpers
def _scene_id(path: str) -> str:
    """The scene id of a file: its base name, which must be usable in an IRI."""
    from affordkb.kb.namespace import scene_graph_iri

    stem = Path(path).stem
    try:
        scene_graph_iri(stem)
    except ValueError:
        raise CLIError(f"the file name {stem!r} is not usable as a scene id (it goes into an IRI): "
                       "rename the file with letters, digits, '-', '_' or '.'") from None
    return stem


def _store(directory: str | None, engine=None):
    """The store of --store DIR (in memory without it); a path that cannot hold one is the user's error."""
    from affordkb.kb.store import Store

    if directory and Path(directory).exists() and not Path(directory).is_dir():
        raise CLIError(f"--store {directory} is a file: give a directory (it is created when missing)")
    try:
        return Store(directory=directory, engine=engine)
    except OSError as e:  # not creatable, not writable, or locked by another process (a running serve)
        raise CLIError(f"cannot open the store in {directory}: {e.strerror or e}") from None


def _open(scene_files: list[str], store_dir: str | None = None, with_engine: bool = True):
    """A store (and engine) with the scene files loaded, each into the scene named by its base name."""
    from affordkb.kb.engine import shared_engine

    engine = shared_engine() if with_engine else None
    store = _store(store_dir, engine)
    reports = [store.load(_scene_id(f), path=f, replace=True) for f in scene_files]
    return store, engine, reports


def _stats(store, scene: str) -> dict:
    """What a scene holds: its triples, parts, spatial relations, collision-risk edges and the types of its nodes."""
    from rdflib import RDF

    from affordkb.kb.namespace import AKB, shorten

    triples = store.triples(scene)
    types = Counter(shorten(str(o)) for _s, p, o in triples if p == RDF.type)
    risks = types.pop("akb:CollisionRisk", 0)
    spatial = {AKB.on, AKB["in"], AKB.above, AKB.beside, AKB.inside, AKB.supporting, AKB.alignedWith,
               AKB.reachableFrom}
    return {"scene": scene, "triples": len(triples), "parts": sum(1 for _s, p, _o in triples if p == AKB.hasPart),
            "relations": sum(1 for _s, p, _o in triples if p in spatial), "risks": risks,
            "types": dict(sorted(types.items()))}


def _summary(store, scene: str) -> str:
    s = _stats(store, scene)
    cats = ", ".join(f"{n} {c}" for c, n in s["types"].items())
    return (f"scene {scene}: {s['triples']} triples; {s['parts']} parts; {s['relations']} spatial relations; "
            f"{s['risks']} collision-risk edges\n  types: {cats}")


def _print_json(args, x) -> None:
    """What `--json` prints: one JSON document, never NaN or Infinity in it, on the standard output main() kept
    for it (print() writes to standard error meanwhile: see main)."""
    from affordkb.kb.answers_json import dumps

    print(dumps(x), file=getattr(args, "json_out", None) or sys.stdout)


def _print_answers(answers, args) -> None:
    from affordkb.kb.answers_json import answers_json
    from affordkb.kb.explain import show

    if args.json:
        _print_json(args, answers_json(answers))  # the HTTP /query response's shape, by the same function
        return
    if not answers.rows:
        print("false.")
        return
    if not answers.variables:
        print("true.")
        return
    cells = [[show(row[v]) for v in answers.variables] for row in answers.rows]
    widths = [max(len(v), *(len(r[i]) for r in cells)) for i, v in enumerate(answers.variables)]
    print("  ".join(v.ljust(w) for v, w in zip(answers.variables, widths)))
    print("  ".join("-" * w for w in widths))
    for r in cells:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    tail = " (more answers exist: raise --limit)" if answers.more else ""
    print(f"{len(cells)} answer(s){tail}")


def _progress(args, text: str) -> None:
    """A progress line: on standard output, or on standard error when standard output carries --json."""
    print(text, file=sys.stderr if getattr(args, "json", False) else sys.stdout, flush=True)


# ---------------------------------------------------------------------- commands
def cmd_load(args) -> int:
    store = _store(args.store)
    loaded = []
    for f in args.files:
        report = store.load(args.scene or _scene_id(f), path=f, replace=not args.merge)
        loaded.append({"file": f, "added": report.added, "valid": True, **_stats(store, report.scene)})
        if not args.json:
            print(f"loaded {f}: {report.added} triples, valid")
            print(_summary(store, report.scene))
    if args.json:
        _print_json(args, {"loaded": loaded, "store": args.store})
    elif args.store:
        print(f"stored in {args.store}")
    store.close()
    return 0


def cmd_query(args) -> int:
    store, engine, _ = _open(args.scene, store_dir=args.store)
    scene = args.scope or (_scene_id(args.scene[0]) if len(args.scene) == 1 else None)
    if args.scope and args.scope not in store.scenes():  # a goal scoped to nothing would see no scene at all
        raise CLIError(f"--in {args.scope}: no such scene; scenes: {', '.join(store.scenes()) or 'none'} "
                       "(load one with --scene FILE or keep them in --store DIR)")
    goal = args.goal.strip().rstrip(".")
    # A bad goal is the user's error. The engine reports what Prolog refuses (syntax, limits) and what Python
    # cannot read of an answer (an integer past Python's digit limit) as QueryError; the printers' recursion
    # is caught here.
    try:
        return _query(engine, goal, scene, args)
    except RecursionError:  # json.loads and the printers recurse once per level of the term
        raise CLIError("an answer is nested too deeply for Python to decode: ask for part of it (arg/3) or for "
                       "its text (format(atom(A), '~q', [X]))") from None


def _query(engine, goal: str, scene: str | None, args) -> int:
    from affordkb.kb.explain import render_proof

    if args.explain:
        answers = engine.query(f"explain(({goal}), Proof__)", scene=scene, limit=args.limit, time_limit=args.timeout)
        if args.json:  # the answers as /query gives them, and beside them each answer's proof term
            from affordkb.kb.answers_json import answers_json, json_value
            from affordkb.kb.engine import Answers

            proofs = [row.pop("Proof__") for row in answers.rows]
            shown = Answers([v for v in answers.variables if v != "Proof__"], answers.rows, answers.more)
            _print_json(args, {**answers_json(shown), "proofs": [json_value(p) for p in proofs]})
            return 0 if answers.rows else 1
        for i, row in enumerate(answers.rows, 1):
            proof = row.pop("Proof__")
            print(f"answer {i}: " + (", ".join(f"{k} = {_show(v)}" for k, v in row.items()) or "true"))
            print(render_proof(proof, indent=1))
        if not answers.rows:
            print("false.")
        return 0 if answers.rows else 1
    answers = engine.query(goal, scene=scene, limit=args.limit, time_limit=args.timeout)
    _print_answers(answers, args)
    return 0 if answers.rows else 1


def _show(v):
    from affordkb.kb.explain import show

    return show(v)


def cmd_export(args) -> int:
    store = _store(args.store)
    out = []
    for item in args.scenes:
        if Path(item).is_file():
            scene = _scene_id(item)
            store.load(scene, path=item, replace=True)
        else:
            scene = item
            if scene not in store.scenes():  # not has_scene(): a path such as /x.ttl is no scene id to ask for
                known = ", ".join(store.scenes()) or "none"
                raise CLIError(f"no scene {scene!r} (and no such file); scenes in the store: {known}")
        out.append(store.export(scene, args.format))
    text = "\n".join(out)
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def cmd_repl(args) -> int:
    from affordkb.kb.goals import goal
    from affordkb.kb.store import Store

    swipl = shutil.which("swipl")
    if swipl is None:
        raise CLIError("swipl is not installed: run `make venv` (it installs swi-prolog-nox)")
    checker = Store(engine=None)  # validate the scene files first: a bad file gets our clear error
    for f in args.scene:
        checker.load(_scene_id(f), path=f, replace=True)
    loader = paths.rules_loader()
    goals = [goal("consult", str(loader)), "load_kb"]
    goals += [goal("load_scene", str(Path(f).resolve())) for f in args.scene]
    goals += ["use_module(library(semweb/rdf_portray))", "rdf_portray_as(prefix:id)"]
    banner = ("affordkb REPL: SWI-Prolog with the rules of rules/ and the knowledge of kb/. "
              "Try  grasp_part(pouring, mug0, P).  Edit a rule file and type  make.  to reload.")
    goals.append(goal("format", "user_error", "~w~n", [banner]))
    argv = [swipl, "-q"] + [x for g in goals for x in ("-g", g)]
    os.execv(swipl, argv)
    return 0  # not reached


def cmd_demo(args) -> int:
    if not args.kb_only:
        from affordkb.demo import run_demo

        return run_demo(args.instruction, scene=args.scene, seed=args.seed, out_dir=args.out,
                        execute=not args.no_execute, encoder=args.encoder, perception=args.perception,
                        video=args.video)
    return kb_demo()


def _mp4(path: str) -> str:
    """`demo --video`'s argument: an .mp4 file (ffmpeg picks the container by the suffix)."""
    if not path.lower().endswith(".mp4"):
        raise argparse.ArgumentTypeError(f"a video is an .mp4 file, not {path!r}")
    return path


def kb_demo() -> int:
    """Sample grasp questions on examples/kitchen.ttl: the knowledge base alone, no simulation."""
    from affordkb.kb.explain import render_proof, show

    scene_file = str(paths.root() / EXAMPLE_SCENE)
    print(f"affordkb {__version__} demo: the knowledge base answers grasp questions on {EXAMPLE_SCENE}")
    store, engine, reports = _open([scene_file])
    print(_summary(store, reports[0].scene))
    scene = reports[0].scene
    questions = [
        ("Which part of the mug do I grasp to pour?", "grasp_part(pouring, mug0, Part)"),
        ("Which part of the knife must I never grasp when cutting?", "forbidden_part(cutting, knife0, Part)"),
        ("Which part of the knife do I grasp to cut?", "grasp_part(cutting, knife0, Part)"),
        ("The paper's query: a graspable, collision-free part of cup1?",
         "object(cup1), has_part(cup1, Part), affordance(Part, grasp), collision_free(Part, scene)"),
        ("The gripper holds the bottle: must it replan?", "replan_needed(Object, Reason)"),
    ]
    for text, goal in questions:
        answers = engine.query(goal, scene=scene)
        print(f"\n? {text}\n  {goal}.")
        if not answers.rows:
            print("  false.")
        for row in answers.rows:
            print("  " + ", ".join(f"{k} = {show(v)}" for k, v in row.items()))
    why = engine.query("explain(grasp_part(pouring, mug0, P), Proof)", scene=scene, limit=1)
    print("\nWhy the handle? explain(grasp_part(pouring, mug0, P), Proof):")
    print(render_proof(why.rows[0]["Proof"], indent=1))
    return 0


def cmd_scene(args) -> int:
    from affordkb.kb.store import knowledge_graph
    from affordkb.perception.scene_graph import SceneGraphBuilder
    from affordkb.pipeline import Pipeline
    from affordkb.sim.builtin import SCENES
    from affordkb.sim.params import ROBOT_BASE

    names = list(SCENES) if args.name == "all" else [args.name]
    unknown = [n for n in names if n not in SCENES]
    if unknown:
        raise CLIError(f"no built-in scene {unknown[0]!r}; scenes: {', '.join(SCENES)}, or all")
    kb = knowledge_graph()
    builder = SceneGraphBuilder(kb, detector=args.detector, encoder=args.encoder, robot_base=ROBOT_BASE)
    _progress(args, f"perception: detector {builder.detector.name}, grounding encoder {builder.grounder.encoder_name}")
    store, engine, _ = _open([])
    rows, done = [], []
    for name in names:
        p = Pipeline(name, seed=args.seed, engine=engine, store=store, camera=args.camera, size=args.size,
                     builder=builder, perception=args.perception)
        layout = p.layout
        _progress(args, f"scene {name}: settling {len(layout.models)} objects and rendering {args.camera} ...")
        p.reset()
        graph = p.perceive(target=args.target or p.target)
        added, _removed = p.written
        rows.append((name, len(layout.models), len(graph.objects), graph.triplets(), added))
        wrote = []
        if args.show:
            from affordkb.perception.draw import draw

            out = Path(args.show)
            if len(names) > 1:
                out = out.with_name(f"{out.stem}-{name}{out.suffix or '.png'}")
            draw(p.frame, graph, out, title=f"{name}: {len(graph.objects)} objects, {graph.triplets()} triplets")
            wrote.append(str(out))
        if args.ttl:
            Path(args.ttl).write_text(store.export(name))
            wrote.append(args.ttl)
        done.append({"scene": name, "seed": args.seed, "camera": args.camera, "perception": args.perception,
                     "objects_in_scene": len(layout.models), "detected": len(graph.objects),
                     "triplets": graph.triplets(), "rdf_triples": added, "graph": _graph_json(graph),
                     "risk_edges": [{"source": e.source, "target": e.target, "risk": e.risk, "distance": e.distance,
                                     "trajectory": e.trajectory} for e in graph.risks], "wrote": wrote})
        if args.json:
            continue
        print(f"\nscene {name} (seed {args.seed}, camera {args.camera}): {len(graph.objects)} objects detected "
              f"of {len(layout.models)}, {graph.triplets()} scene-graph triplets, {added} RDF triples written")
        for a, prop, b in graph.relations:
            if b != "robot0":
                print(f"  {a} {str(prop).split('#')[1]} {b}")
        for e in sorted(graph.risks, key=lambda e: -e.risk):
            print(f"  risk {e.source} -> {e.target}: {e.risk:.3f} (d = {e.distance * 100:.1f} cm"
                  f"{', on the path' if e.trajectory else ''})")
        for f in wrote:
            print(f"  wrote {f}")
    if args.json:
        _print_json(args, {"detector": builder.detector.name, "encoder": builder.grounder.encoder_name, "scenes": done})
    elif len(rows) > 1:
        print("\nscene            objects in scene  detected  triplets  RDF triples")
        for name, n, d, t, a in rows:
            print(f"{name:16} {n:16d} {d:9d} {t:9d} {a:12d}")
    return 0


def _graph_json(graph) -> dict:
    """A scene graph in the JSON POST /scenes takes (api.models.SceneGraphIn): what `scene --json` prints."""
    def local(iri) -> str:
        return str(iri).rsplit("#", 1)[-1]

    objects = []
    for o in graph.objects:
        com = None if o.centre_of_mass is None else (o.centre_of_mass - o.position).tolist()  # object frame, as RDF
        objects.append({"name": o.name, "category": local(o.category),
                        "parts": [{"name": q.name, "category": local(q.cls)} for q in o.parts],
                        "confidence": round(float(o.confidence), 3), "position": o.position.tolist(),
                        "dimensions": o.extent.tolist(), "centre_of_mass": com,
                        "mass": None if o.mass is None else float(o.mass)})
    return {"objects": objects, "relations": [[a, local(prop), b] for a, prop, b in graph.relations],
            "affordances": [[a.subject, local(a.affordance)] for a in graph.written_affordances],
            "risks": [{"source": e.source, "target": e.target, "risk": round(e.risk, 3), "time": float(graph.time)}
                      for e in graph.risks], "held": graph.held}


def cmd_plan(args) -> int:
    import numpy as np

    if args.frame:
        p, obj = _perceive_frame_file(args)
    else:
        from affordkb.pipeline import Pipeline
        from affordkb.sim.builtin import SCENES

        if args.scene not in SCENES:
            raise CLIError(f"no built-in scene {args.scene!r}; scenes: {', '.join(SCENES)}")
        p = Pipeline(args.scene, seed=args.seed, encoder=args.encoder, perception=args.perception)
        obj = args.object or p.target
        _progress(args, f"scene {args.scene} (seed {args.seed}): settling, rendering, perceiving ...")
        p.reset()
        graph = p.perceive()
        names = sorted(o.name for o in graph.objects)
        if obj not in names:
            raise CLIError(f"no perceived object {obj!r} in scene {args.scene}; perceived: {', '.join(names)}")
        p.perceive(target=obj)
    try:
        plan, target, _checker = p.plan(args.task, obj, args.method)
    except ValueError as e:  # an unknown task or method, named with the known ones
        raise CLIError(str(e)) from None
    if args.json:
        _print_json(args, plan.to_dict(top=args.top))
    else:
        print(plan.summary(top=args.top))
        print(f"sampling + scoring + collision checks {plan.timings['sample_score_check']:.0f} ms, "
              f"reasoning {plan.timings['reason']:.0f} ms")
        if plan.explanation:
            lines = plan.explanation.splitlines()
            print("why (explain/2):\n  " + "\n  ".join(lines if args.explain else lines[:25]))
            if len(lines) > 25 and not args.explain:
                print(f"  ... {len(lines) - 25} more lines (--explain prints them all)")
    if args.graspnet:
        np.save(args.graspnet, plan.to_graspnet())
        _progress(args, f"wrote {args.graspnet} ({len(plan.ranked)} rows of graspnetAPI's 17 floats)")
    if args.show:
        from affordkb.grasp.draw import draw_grasps

        _progress(args, f"wrote {draw_grasps(plan, target, args.show, top=args.top)}")
    return 0 if plan.ranked else 1


def _perceive_frame_file(args):
    """`plan --frame FILE.npz`: the frame perceived into an in-memory store, no simulator; (scene, object)."""
    import zipfile

    from affordkb.perceived_scene import PerceivedScene
    from affordkb.perception.detectors.base import BackendUnavailable, make_detector
    from affordkb.perception.frame import FrameError, RGBDFrame

    if args.perception == "oracle":
        raise CLIError("--perception oracle needs a simulator to ask; a frame (--frame) has none")
    if not args.object:
        raise CLIError("--frame needs --object: the object to grasp (e.g. mug0)")
    try:
        frame = RGBDFrame.load(args.frame)
        frame.validate()
    except FileNotFoundError:
        raise CLIError(f"--frame {args.frame}: no such file") from None
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as e:  # FrameError is a ValueError
        raise CLIError(f"--frame {args.frame}: not a frame (the .npz RGBDFrame.save writes): {e}") from None
    detector = None  # the default reads the frame's segmentation
    if frame.instance_ids is None:
        try:
            detector = make_detector("owlv2", fallback=None)
        except BackendUnavailable as e:
            raise CLIError(f"--frame {args.frame} has no segmentation (instance_ids) and the owlv2 detector that "
                           f"finds objects without it is unavailable: {e}") from None
    p = PerceivedScene("frame", encoder=args.encoder)  # an in-memory store of its own
    _progress(args, f"frame {args.frame} ({frame.shape[1]} x {frame.shape[0]}, camera {frame.camera or '?'}): "
              "perceiving ...")
    try:
        graph = p.perceive_frame(frame, detector=detector)
        names = sorted(o.name for o in graph.objects)
        if args.object not in names:
            raise CLIError(f"no perceived object {args.object!r} in {args.frame}; perceived: {', '.join(names)}")
        p.perceive_frame(frame, target=args.object, detector=detector)  # the risk edges from the object
    except FrameError as e:
        raise CLIError(f"--frame {args.frame}: {e}") from None
    return p, args.object


SERVE_NOTES = """
endpoints (details and schemas at /docs, the spec at /openapi.json):
  GET    /health                  the server and its Prolog engine answer
  GET    /scenes                  the scenes held
  POST   /scenes[?id=ID]          create: Turtle, JSON-LD, N-Triples, a JSON scene graph, or
                                  {"builtin": NAME, "seed": N} (simulated and perceived: plannable)
  GET    /scenes/ID               Turtle, JSON-LD or N-Triples, by Accept
  PATCH  /scenes/ID               {"add": RDF, "remove": RDF, "format": "turtle"}, one validated transaction
  DELETE /scenes/ID
  POST   /scenes/ID/query         {"goal", "limit", "timeout_ms"}: sandboxed (an allow-list), answers as JSON
  POST   /scenes/ID/plan          {"task", "object"} or {"instruction"}, "method": a GraspPlan (built-in scenes)
  GET    /scenes/ID/risk          collision-risk edges and gripped objects
  GET    /scenes/ID/replan        replan_needed/2: must the robot replan?
Errors are application/problem+json naming the part of the request at fault. With a token, every write,
query and plan needs `Authorization: Bearer T`; reads do not. Requests must name this server in Host
(--allowed-host). Limits (body size, query time, inferences, answers, text and stack sizes, the engine's
queue) are in src/affordkb/api/limits.json. The README's "Threat model" says what a client can and cannot do."""


def _store_url(url: str) -> str:
    """--store-url checked: an http(s) URL of a SPARQL server that answers now; a warning unless it is loopback."""
    from affordkb.kb.errors import StoreUnavailable
    from affordkb.kb.sparql_http import SparqlClient

    try:
        client = SparqlClient(url, timeout_s=10)
    except ValueError as e:
        raise CLIError(f"--store-url {e}") from None
    try:
        client.ping()
    except StoreUnavailable as e:
        raise CLIError(f"--store-url: {e}. Start the store first: oxigraph serve --location DIR --bind "
                       "127.0.0.1:7878") from None
    finally:
        client.close()
    if not client.endpoint.is_loopback():
        print(f"affordkb serve: warning: --store-url {client.endpoint.url} is not this machine's loopback. "
              "oxigraph serve has no authentication: whoever reaches that address reads and changes every scene. "
              "Bind it to loopback or to a private network that no client of this service can reach",
              file=sys.stderr, flush=True)
    return client.endpoint.url


def cmd_serve(args) -> int:
    try:
        import uvicorn

        from affordkb.api import Limits, Settings, create_app
        from affordkb.api.app import SETTINGS_ENV
        from affordkb.api.hosts import host_names
    except ImportError as e:
        raise CLIError(f"the HTTP service needs the api extra: pip install 'affordkb[api]' ({e})") from None
    if args.store and args.store_url:
        raise CLIError("--store and --store-url: give one, a folder for one process or a SPARQL server to share")
    if args.workers > 1 and not args.store_url:
        raise CLIError(f"--workers {args.workers} needs --store-url URL: each worker process has its own Prolog "
                       "engine and mirror, and they share scenes only through a SPARQL server (oxigraph serve "
                       "--location DIR --bind 127.0.0.1:7878); --store DIR and the in-memory store belong to one "
                       "process")
    store_url = _store_url(args.store_url) if args.store_url else None
    hosts = host_names(args.host, args.port, args.allowed_host or ())
    settings = Settings(store=args.store, token=args.token or os.environ.get("AFFORDKB_TOKEN"), allowed_hosts=hosts,
                        limits=Limits.load(max_body_bytes=args.max_body, engine_queue_max=args.engine_queue_max),
                        store_url=store_url, query_threads=max(0, args.query_threads))
    if not args.allowed_host and args.host in ("0.0.0.0", "::"):
        print("affordkb serve: listening on every address, but answering only Host localhost, 127.0.0.1 and [::1]: "
              "give this machine's names with --allowed-host NAME", file=sys.stderr, flush=True)
    if store_url:
        where = (f"shared in the SPARQL server {store_url} by {args.workers} worker process"
                 f"{'es' if args.workers > 1 else ''}")
    elif args.store:
        where = f"on disk in {args.store}"
    else:
        where = "in memory (gone at exit: use --store DIR to keep them)"
    print(f"affordkb serve: http://{args.host}:{args.port}/docs ; scenes {where}; "
          f"{'bearer token required for writes and queries' if settings.token else 'no token'}", flush=True)
    if args.workers == 1:
        uvicorn.run(create_app(settings), host=args.host, port=args.port, log_level=args.log_level,
                    workers=1)  # one process: the one Prolog engine thread writes, its readers prove queries
        return 0
    # Several processes: uvicorn starts each from an import string, and each builds its own service (engine,
    # mirror) from the settings passed down in the environment.
    os.environ[SETTINGS_ENV] = settings.to_json()
    uvicorn.run("affordkb.api.app:create_app_from_environment", factory=True, host=args.host, port=args.port,
                log_level=args.log_level, workers=args.workers)
    return 0


BENCHMARKS = {
    "kb": ("kb_ingest", "bulk load and control-step latency of the store, the mirror and replan_needed/2"),
    "scene-graph": ("scene_graph", "scene-graph build time and the risk update of the gripped object"),
    "grasp": ("grasp", "sampling, scoring and collision-check rates; one plan in clutter"),
    "sim": ("sim_speed", "skills layer against robosuite's env.step; MuJoCo steps and render rates"),
    "tasks": ("task_runs", "episodes per minute and where an episode's time goes (KB, physics, render...)"),
    "http": ("http_service", "latency and throughput of /query and /plan at 1, 8, 32 clients; memory"),
    "pose": ("pose", "ms per frame per object: estimation from scratch, a tracking update, the filter's predict"),
    "com": ("com_error", "the perceived centre of mass against the simulator's, per category (mm)"),
}


def cmd_bench(args) -> int:
    import subprocess

    if args.name is None:
        for name, (script, what) in BENCHMARKS.items():
            print(f"  {name:12s} bench/{script}.py: {what}")
        return 0
    script = paths.root() / "bench" / f"{BENCHMARKS[args.name][0]}.py"
    if not script.is_file():
        raise CLIError(f"{script} is not here: the benchmarks live in the source checkout's bench/ folder")
    # -P: the script's folder must not come first on sys.path (a script there could shadow a module).
    return subprocess.call([sys.executable, "-P", str(script), *args.args])


# ---------------------------------------------------------------------- parser
def positive_int(text: str) -> int:
    """An argparse type: a whole number of at least 1 (0 answers would only ever print `false.`)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be 1 or more, not {text}")
    return n


def positive_seconds(text: str) -> float:
    """An argparse type: a finite number of seconds above 0 (Prolog stops a goal at once at 0 or less)."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number of seconds: {text!r}") from None
    if not (0.0 < x < float("inf")):
        raise argparse.ArgumentTypeError(f"must be a number of seconds above 0, not {text}")
    return x


EPILOG = """examples:
  affordkb load examples/kitchen.ttl
  affordkb query --scene examples/kitchen.ttl "grasp_part(pouring, mug0, P)"
  affordkb repl --scene examples/kitchen.ttl
  affordkb export --format json-ld examples/kitchen.ttl

exit status, every command:
  0  answered: the goal is true, the plan has an acceptable grasp, the pose was found, the work is done
  1  no answer: the goal is false, no grasp is acceptable, the pose is lost; `run`: a trial ended in an
     error (standard error says how many)
  2  your error, named in one line on standard error: a bad argument, a bad goal (a syntax error in it,
     an unknown task, scene, method or object), a missing or invalid file
  3  an internal error (a bug): one line on standard error; `affordkb --debug COMMAND ...` shows the traceback

--json (load, query, plan, scene, run and run --list, pose, pose-eval) prints one JSON document on standard
output and progress on standard error. Answers have the shape HTTP's /query gives: {"variables", "answers",
"count", "more"}, an IRI as {"iri": ...}, a literal as {"literal", "datatype", "lang"}, a compound term as
{"functor", "args"}. JSON has no NaN or Infinity: a non-finite number is the string "nan", "inf" or "-inf".
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="affordkb", description=__doc__ + " Affordance-aware manipulation driven by "
                                "an RDF knowledge base mirrored into SWI-Prolog.",
                                epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--version", action="version", version=f"affordkb {__version__}")
    p.add_argument("--debug", action="store_true", help="print the traceback of an internal error (exit status 3)")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name, help, func, example):
        sp = sub.add_parser(name, help=help, description=help, epilog=f"example:\n  {example}",
                            formatter_class=argparse.RawDescriptionHelpFormatter)
        sp.set_defaults(func=func)
        return sp

    sp = add("demo", "the main job: perceive a cluttered scene, plan \"pour with the mug\" and let the Panda pick; "
             "when no grasp reaches the part the task needs, it turns the object first if turn_first/3 allows "
             "(--seed 17 does)",
             cmd_demo, 'affordkb demo --instruction "cut with the knife" --scene kitchen')
    sp.add_argument("--instruction", default="pour with the mug", help='what to do (default "pour with the mug")')
    sp.add_argument("--scene", default="clutter", help="built-in scene (default clutter)")
    sp.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    sp.add_argument("--out", default="runs", help="where each run's folder (runs/demo-DATE-TIME) goes (default runs)")
    sp.add_argument("--no-execute", action="store_true", help="plan, but do not run the Panda")
    sp.add_argument("--encoder", default="auto", choices=["auto", "sentence", "lexical"], help="grounding encoder")
    sp.add_argument("--kb-only", action="store_true",
                    help="only the knowledge base: sample grasp questions on examples/kitchen.ttl")
    sp.add_argument("--perception", default="perceived", choices=["perceived", "oracle"],
                    help=PERCEPTION_HELP)
    sp.add_argument("--video", metavar="FILE.mp4", type=_mp4,
                    help="record the Panda's pick into this MP4 (the agent camera, with the grasp and the monitor's "
                         "triggers); default none, and nothing is rendered for it")

    sp = add("load", "validate RDF files against the shapes, load them and print a summary", cmd_load,
             "affordkb load examples/kitchen.ttl --store ~/.affordkb/store")
    sp.add_argument("files", nargs="+", metavar="FILE", help="Turtle (.ttl), N-Triples (.nt) or JSON-LD (.jsonld)")
    sp.add_argument("--store", metavar="DIR", help="keep the scenes on disk here (Oxigraph); default: in memory")
    sp.add_argument("--scene", metavar="ID", help="load into this scene id (default: each file's base name)")
    sp.add_argument("--merge", action="store_true", help="add to the scene instead of replacing it")
    sp.add_argument("--json", action="store_true", help="print what was loaded as JSON")

    sp = add("query", "prove a Prolog goal over the knowledge base and print its answers", cmd_query,
             'affordkb query --scene examples/kitchen.ttl "grasp_part(pouring, mug0, P)"')
    sp.description += ("\nNot sandboxed: the goal runs with your rights (files, shell), as in the REPL; the HTTP "
                       "/query is sandboxed.")
    sp.add_argument("goal", metavar="GOAL", help="a Prolog goal; local names such as mug0 work")
    sp.add_argument("--scene", action="append", default=[], metavar="FILE",
                    help="load this scene file first (repeatable); one file scopes the goal to it")
    sp.add_argument("--store", metavar="DIR", help="also use the scenes kept in this on-disk store")
    sp.add_argument("--in", dest="scope", metavar="ID", help="scope the goal to this scene id")
    sp.add_argument("--json", action="store_true", help="print the answers as JSON, as the HTTP /query answers them "
                    "({\"variables\", \"answers\", \"count\", \"more\"}, an IRI as {\"iri\": ...}); with "
                    "--explain also \"proofs\"")
    sp.add_argument("--explain", action="store_true", help="print the proof of each answer")
    sp.add_argument("--limit", type=positive_int, default=100,
                    help="at most this many answers, 1 or more (default 100)")
    sp.add_argument("--timeout", type=positive_seconds, default=5.0,
                    help="seconds before the goal is stopped, above 0 (default 5)")

    sp = add("repl", "the SWI-Prolog toplevel with the rules and the scene loaded", cmd_repl,
             "affordkb repl --scene examples/kitchen.ttl")
    sp.add_argument("--scene", action="append", default=[], metavar="FILE", help="scene file to load (repeatable)")

    sp = add("scene", "perceive a built-in simulated scene and write its scene graph to the knowledge base",
             cmd_scene, "affordkb scene clutter --show clutter.png")
    sp.add_argument("name", nargs="?", default="clutter",
                    help="clutter, clutter-bottle, mug-on-plate, bowl-in-basket, kitchen, or all (default clutter)")
    sp.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    sp.add_argument("--camera", default="agentview", help="camera to perceive from (default agentview)")
    sp.add_argument("--size", type=int, default=256, help="image width and height in pixels (default 256)")
    sp.add_argument("--target", help="object the risk edges go from (default: the scene's target)")
    sp.add_argument("--detector", default="sim", help="sim, or owlv2 with local weights (default sim)")
    sp.add_argument("--encoder", default="auto", choices=["auto", "sentence", "lexical"],
                    help="grounding encoder (default auto: the sentence model when installed)")
    sp.add_argument("--show", metavar="PNG", help="write a picture: boxes, labels, relations, risk, and the graph")
    sp.add_argument("--ttl", metavar="FILE", help="write the scene graph as Turtle")
    sp.add_argument("--json", action="store_true", help="print each scene graph as JSON (the shape POST /scenes "
                    "takes, under 'graph'); progress goes to standard error")
    sp.add_argument("--perception", default="perceived", choices=["perceived", "oracle"],
                    help=PERCEPTION_HELP)

    sp = add("plan", "plan a grasp for a task in a built-in scene, or in a camera frame, and print the plan and why",
             cmd_plan, "affordkb plan --scene clutter --task pouring --object mug0 --method full --show grasps.png\n"
             "  affordkb plan --frame frame.npz --task pouring --object mug0 --json")
    sp.add_argument("--scene", default="clutter", help="built-in scene (default clutter)")
    sp.add_argument("--frame", metavar="NPZ", help="plan in this RGB-D frame instead (the .npz RGBDFrame.save "
                    "writes, e.g. from a real camera): no simulator; --scene and --seed are not used")
    sp.add_argument("--task", required=True, help="pouring, cutting, pick_and_place, use_tool, handover ...")
    sp.add_argument("--object", help="object to grasp (default: the scene's target)")
    sp.add_argument("--method", default="full", choices=["full", "geometry", "collision", "com"],
                    help="full: knowledge + eq. 3 + path collisions (default); geometry: s_geom and a static check "
                         "at the grasp; collision: s_geom and the approach/lift path; com: eq. 3 and a static check")
    sp.add_argument("--seed", type=int, default=0, help="scene seed (default 0)")
    sp.add_argument("--top", type=int, default=5, help="grasps to print and draw (default 5)")
    sp.add_argument("--json", action="store_true", help="print the plan as JSON (as POST /scenes/ID/plan answers); "
                    "progress goes to standard error")
    sp.add_argument("--explain", action="store_true", help="print the whole proof")
    sp.add_argument("--graspnet", metavar="NPY", help="save the ranked grasps as graspnetAPI rows (N x 17)")
    sp.add_argument("--show", metavar="PNG", help="draw the top grasps on the object")
    sp.add_argument("--encoder", default="auto", choices=["auto", "sentence", "lexical"], help="grounding encoder")
    sp.add_argument("--perception", default="perceived", choices=["perceived", "oracle"],
                    help=PERCEPTION_HELP)

    sp = add("serve", "serve grasp plans and sandboxed knowledge queries over HTTP (OpenAPI at /docs)", cmd_serve,
             "affordkb serve --port 8000 --store scenes.db --token s3cret\n"
             "  curl -H 'Authorization: Bearer s3cret' -H 'Content-Type: text/turtle' "
             "--data-binary @examples/kitchen.ttl 'localhost:8000/scenes?id=kitchen'\n"
             "  curl -H 'Authorization: Bearer s3cret' -H 'Content-Type: application/json' "
             "-d '{\"goal\": \"grasp_part(pouring, mug0, P)\"}' localhost:8000/scenes/kitchen/query\n"
             "  curl -H 'Authorization: Bearer s3cret' -H 'Content-Type: application/json' "
             "-d '{\"builtin\": \"clutter\", \"seed\": 0}' 'localhost:8000/scenes?id=clutter'\n"
             "  curl -H 'Authorization: Bearer s3cret' -H 'Content-Type: application/json' "
             "-d '{\"task\": \"pouring\", \"object\": \"mug0\"}' localhost:8000/scenes/clutter/plan\n"
             "  oxigraph serve --location scenes.oxigraph --bind 127.0.0.1:7878 &   # a store to share (no auth)\n"
             "  affordkb serve --workers 2 --store-url http://127.0.0.1:7878 --token s3cret\n"
             + SERVE_NOTES)
    sp.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1, this machine only)")
    sp.add_argument("--port", type=int, default=8000, help="port (default 8000)")
    sp.add_argument("--store", metavar="DIR", help="keep scenes on disk here (Oxigraph); they survive restarts, even "
                    "kill -9. Without it scenes live in memory")
    sp.add_argument("--store-url", metavar="URL", help="keep scenes in this SPARQL server instead, shared by every "
                    "worker and every serve that names it: `oxigraph serve --location DIR --bind 127.0.0.1:7878` "
                    "and --store-url http://127.0.0.1:7878. It has no authentication: keep it on loopback or a "
                    "private network (a warning says so otherwise). RDF scenes only (no builtin, no frames)")
    sp.add_argument("--workers", type=positive_int, default=1, metavar="N", help="worker processes, each with its "
                    "own Prolog engine and mirror (default 1); more than 1 needs --store-url")
    sp.add_argument("--token", metavar="T", help="require `Authorization: Bearer T` for every write and query "
                    "(default: $AFFORDKB_TOKEN, else none)")
    sp.add_argument("--max-body", type=int, metavar="BYTES", help="largest request body (default: api/limits.json)")
    sp.add_argument("--allowed-host", action="append", metavar="HOST", help="answer requests whose Host header is "
                    "HOST (with the port or without; repeatable; '*' for any). Others get 400, which stops DNS "
                    "rebinding from a web page. Default: the --host address, localhost, 127.0.0.1 and [::1]")
    sp.add_argument("--engine-queue-max", type=int, metavar="N", help="sandboxed queries that may wait for the "
                    "Prolog engine; more get 503 with Retry-After (default: api/limits.json)")
    sp.add_argument("--query-threads", type=int, default=2, metavar="N", help="threads with a SWI-Prolog engine "
                    "each that prove the clients' sandboxed goals side by side, in each worker process (default 2; "
                    "0: the one engine thread proves them, between the writes). Writes stay on the one engine thread")
    sp.add_argument("--log-level", default="warning", choices=["critical", "error", "warning", "info", "debug"],
                    help="uvicorn's log level (default warning)")

    sp = add("export", "write a scene as Turtle, N-Triples or JSON-LD", cmd_export,
             "affordkb export --format json-ld examples/kitchen.ttl")
    sp.add_argument("scenes", nargs="+", metavar="SCENE", help="a scene file, or a scene id in --store")
    sp.add_argument("--store", metavar="DIR", help="the on-disk store holding the scenes")
    sp.add_argument("--format", default="turtle", choices=["turtle", "nt", "json-ld"], help="default turtle")
    sp.add_argument("--out", metavar="FILE", help="write here instead of standard output")
    sp = add("bench", "run one of the benchmarks in bench/ (each prints its figures and the command)", cmd_bench,
             "affordkb bench kb --triples 100000 --steps 1000")
    sp.add_argument("name", nargs="?", choices=list(BENCHMARKS), help="which benchmark; none: list them")
    sp.add_argument("args", nargs=argparse.REMAINDER, help="arguments for the benchmark script (see its --help)")

    from affordkb.tasks.command import add_parser as add_run_parser
    from affordkb.tasks.pose_command import add_parsers as add_pose_parsers

    add_run_parser(sub)
    add_pose_parsers(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    from affordkb.kb.errors import KBError
    from affordkb.pose.errors import PoseError

    # Offscreen rendering on the CPU unless the user chose a backend; weights only from disk.
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
    os.environ.setdefault("HF_HUB_OFFLINE", "1")

    args = build_parser().parse_args(argv)
    quiet = contextlib.nullcontext()
    if getattr(args, "json", False):  # standard output carries the JSON alone; progress and a library's
        args.json_out = sys.stdout     # chatter (robosuite prints warnings at import) go to standard error
        quiet = contextlib.redirect_stdout(sys.stderr)
    try:
        with quiet:
            return args.func(args)
    except (KBError, CLIError, PoseError, FileNotFoundError, LookupError) as e:
        print(f"affordkb {args.command}: error: {e}", file=sys.stderr)
        return USER_ERROR
    except BrokenPipeError:
        return 0
    except Exception as e:  # noqa: BLE001 - anything else is our bug: one line, the traceback on request
        if args.debug:
            traceback.print_exc()
        else:
            what = ": ".join([type(e).__name__, *str(e).strip().splitlines()[:1]])
            print(f"affordkb {args.command}: internal error: {what} "
                  f"(run `affordkb --debug {args.command} ...` for the traceback)", file=sys.stderr)
        return INTERNAL_ERROR


if __name__ == "__main__":
    sys.exit(main())
