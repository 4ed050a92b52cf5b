"""`affordkb run`: batch task runs and their reports (kept here so cli.py stays a list of commands)."""

from __future__ import annotations

import os
import shlex
import sys
import time
from pathlib import Path

HELP = "run suite tasks for several methods, in parallel and resumable, and write the paper's tables"

EPILOG = """\
example:
  affordkb run suite --trials 20 --method geometry,full --workers 2 --out runs/table4
  affordkb run pick_from_clutter --trials 20 --method geometry,collision,com,full --out runs/table3
  affordkb run cut_avoid_blade_grasp use_tool_functional_grasp --trials 5 --ablate rules --out runs/ablation
  affordkb run pick_from_clutter --trials 20 --method geometry,com,full --holding-force --out runs/force
  affordkb run --report-only --out runs/table4
  affordkb run libero_object libero_spatial:3 --trials 10 --method full --out runs/libero

A LIBERO trial is LIBERO's own: its environment for the task's BDDL file, init state TRIAL of the task's
init file (LIBERO's fixed initial states), its success check asked at every control step, and the suite's
step limit (libero_spatial 220, libero_object 280, libero_goal 300, libero_10 520, libero_90 400; other BDDL
files 600: src/affordkb/tasks/libero.json). The robot perceives LIBERO's agentview camera and our planner and
skills drive LIBERO's Panda; today a trial does the goal's first On or In atom (pick, set down), perceived
only, and ends with a stated reason on other goals.

Trials append to OUT/trials.jsonl as they finish; run the same command again to resume an interrupted
run (trials already recorded are skipped). Every method sees the same initial state for a given
(seed, task, trial). The report is OUT/report.md with OUT/table3.png and OUT/table4.png (with both
perception modes: the perceived ones, and table3-oracle.png, table4-oracle.png). Each row records what made
it: the commit ("code", with a fingerprint of the edit when the checkout is dirty), a fingerprint of the
knowledge, rules and settings files ("params"), the perception mode, the contact and noise settings and the
versions of Python, mujoco, robosuite and affordkb; the report names every code and params version. A run
refuses to add trials to an OUT holding rows of another code or params version, or of a perception mode it
does not ask for, unless given --allow-mixed.

Exit status: 0 when every trial reported ran (succeeded or failed), 1 when any ended in an error (an
exception inside the trial; standard error says how many), 2 for a bad argument.
"""


def add_parser(sub) -> None:
    import argparse

    from affordkb.execution.disturbances import DISTURBANCES
    from affordkb.tasks.methods import ABLATIONS, METHODS

    sp = sub.add_parser("run", help=HELP, description=HELP, epilog=EPILOG,
                        formatter_class=argparse.RawDescriptionHelpFormatter)
    sp.set_defaults(func=cmd_run)
    sp.add_argument("tasks", nargs="*", metavar="SUITE|TASK",
                    help="'suite' (all 16 tasks) or task slugs, separated by spaces or commas; `affordkb run --list` "
                    "names them")
    sp.add_argument("--list", action="store_true",
                    help="list the suite's tasks, LIBERO's suites and tasks (when installed), the methods and the "
                         "disturbances, then stop")
    sp.add_argument("--trials", type=int, default=20, help="trials per task and method (default 20, as the paper)")
    sp.add_argument("--method", action="append", default=[], metavar="M[,M...]",
                    help=f"methods to compare (repeatable or comma list): {', '.join(METHODS)} "
                         "(default geometry,full)")
    sp.add_argument("--ablate", action="append", default=[], metavar="PART[,PART...]",
                    help=f"also run the full method without this part: {', '.join(ABLATIONS)}")
    sp.add_argument("--disturb", default="", metavar="D[,D...]",
                    help="disturbances in every trial: "
                         + "; ".join(f"{d.name} ({d.description})" for d in DISTURBANCES.values())
                         + "; default none")
    sp.add_argument("--perception", default="perceived", metavar="MODE[,MODE]",
                    help="perceived (default: noisy sensing, perceived geometry, tracked poses, 'held' felt by the "
                         "gripper; the simulator's state is never read outside the judge and the scripted placement) "
                         "or oracle (the simulator's state, an ablation); both as a comma list")
    sp.add_argument("--holding-force", action="store_true",
                    help="after each pick, measure the least grip force that holds the object through a lift, a carry "
                         "and jerks (a bisection from the state the pick left, which is then restored: the judge's "
                         "measurement, about 10 probes of 2-3 s each); the report adds the force table")
    sp.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1),
                    help="worker processes, or Ray actors with --engine ray (default: min(2, cores))")
    sp.add_argument("--engine", choices=("local", "ray"), default="local",
                    help="where the workers run: local (processes on this machine, the default) or ray (one Ray "
                         "actor of 1 CPU per worker; needs the ray extra: pip install 'affordkb[ray]')")
    sp.add_argument("--address", metavar="auto|HOST:PORT",
                    help="with --engine ray: the Ray cluster to run on ('auto': the one started on this machine by "
                         "`ray start`); default: a local Ray instance for the run, as ray.init() starts")
    sp.add_argument("--seed", type=int, default=0, help="run seed: initial states derive from it (default 0)")
    sp.add_argument("--out", default="runs/tasks", metavar="DIR",
                    help="results and report go here (default runs/tasks)")
    sp.add_argument("--report-only", action="store_true", help="only rebuild the report from OUT/trials.jsonl")
    sp.add_argument("--allow-mixed", action="store_true",
                    help="add trials to an OUT whose rows another commit, other data files or another perception "
                         "mode made (refused by default: the report covers every row in OUT)")
    sp.add_argument("--quiet", action="store_true", help="no progress bar")
    sp.add_argument("--video", metavar="DIR",
                    help="write a rollout video (MP4, the agent camera with the grasp and the monitor's triggers) "
                         "of each failed trial into DIR as TASK-METHOD-TRIAL.mp4 (-MODE too when the run has both "
                         "perception modes); default none, and nothing is rendered")
    sp.add_argument("--video-all", action="store_true", help="with --video: keep a video of every trial")
    sp.add_argument("--json", action="store_true", help="print the summary rows (per perception mode, task and "
                    "method, and 'all' tasks per method) as JSON instead of the Markdown report, which is written "
                    "all the same; with --list, the tasks, methods and disturbances")


def _list(args) -> int:
    import dataclasses

    from affordkb.execution.disturbances import DISTURBANCES
    from affordkb.tasks.methods import METHODS
    from affordkb.tasks.params import trial_params
    from affordkb.tasks.suite import SUITE

    settings = trial_params().disturb
    if args.json:
        from affordkb.kb.answers_json import dumps

        print(dumps({
            "tasks": [{"slug": t.slug, "title": t.title, "reasoning": bool(t.reasoning)} for t in SUITE.values()],
            "methods": [{"name": m.name, "title": m.title, "planner": m.planner, "monitor": bool(m.monitor)}
                        for m in METHODS.values()],
            "disturbances": [{"name": d.name, "description": d.description,
                              "settings": dataclasses.asdict(settings[d.name])} for d in DISTURBANCES.values()]}),
              file=getattr(args, "json_out", None) or sys.stdout)  # main() sends print() to stderr meanwhile
        return 0
    print("tasks:")
    for t in SUITE.values():
        print(f"  {t.slug:28s} {t.title}{'  (reasoning)' if t.reasoning else ''}")
    _list_libero()
    print("methods:")
    for m in METHODS.values():
        print(f"  {m.name:28s} {m.title} (planner {m.planner}, monitor {'on' if m.monitor else 'off'})")
    print("disturbances (--disturb):")
    for d in DISTURBANCES.values():
        sizes = ", ".join(f"{k} {v}" for k, v in dataclasses.asdict(settings[d.name]).items())
        print(f"  {d.name:28s} {d.description} ({sizes})")
    return 0


def _list_libero() -> None:
    from affordkb.sim.libero.install import LiberoMissing, require
    from affordkb.tasks.libero import SUITES, params, suite_tasks

    try:
        require()
    except LiberoMissing as e:
        print(f"LIBERO: {e}")
        return
    for suite in SUITES:
        tasks = suite_tasks(suite)
        print(f"LIBERO {suite} ({len(tasks)} tasks, {params()['max_steps'][suite]} steps each):")
        for t in tasks:
            print(f"  {t.slug:28s} {t.name}")


def resolve_any(names: list[str]) -> list[str]:
    """Task slugs for names on the command line: our suite's (tasks.suite) and LIBERO's (tasks.libero)."""
    from affordkb.tasks.libero import is_libero_name, resolve
    from affordkb.tasks.suite import resolve_tasks

    out: list[str] = []
    for n in (n for name in names for n in name.split(",") if n):
        if is_libero_name(n):
            slugs = [t.slug for t in resolve(n)]
        else:
            try:
                slugs = [t.slug for t in resolve_tasks(n)]
            except KeyError as ours:
                slugs = _libero_named(n, ours)
        out += [s for s in slugs if s not in out]
    return out


def _libero_named(name: str, ours: KeyError) -> list[str]:
    """A name that is none of our tasks: a LIBERO task's (libero_spatial's names start with no scene), or the
    error naming ours and where LIBERO's are listed."""
    from affordkb.sim.libero.install import LiberoMissing
    from affordkb.tasks.libero import resolve

    try:
        return [t.slug for t in resolve(name)]
    except (KeyError, LiberoMissing):
        raise KeyError(f"{ours.args[0]}; nor is it a LIBERO task (`affordkb run --list` names them)") from None


def cmd_run(args) -> int:
    from affordkb.sim.libero.install import LiberoMissing

    try:
        return _run(args)
    except LiberoMissing as e:
        raise LookupError(str(e)) from None
    except (ValueError, KeyError) as e:
        # The CLI prints LookupErrors as user errors (exit status 2). Not CLIError: under `python -m
        # affordkb.cli` that class is __main__'s, another than the one an import here would get.
        # KeyError's text is the repr of its message: pass the message itself.
        raise LookupError(e.args[0] if e.args else str(e)) from None


def _run(args) -> int:
    from affordkb.tasks import report, runner
    from affordkb.tasks.methods import resolve_methods

    if args.list:
        return _list(args)
    out = Path(args.out)
    command = "affordkb " + " ".join(shlex.quote(a) for a in sys.argv[1:]) if sys.argv[1:] else "affordkb run"
    if args.report_only:
        rows = runner.load_results(out)
        if not rows:
            raise ValueError(f"no trials recorded in {out / runner.RESULTS}")
    else:
        if not args.tasks:
            raise ValueError("name the tasks to run: 'suite' or task slugs (see `affordkb run --list`)")
        if args.trials < 1 or args.workers < 1:
            raise ValueError("--trials and --workers must be at least 1")
        if args.video_all and not args.video:
            raise ValueError("--video-all keeps every trial's video: it needs --video DIR")
        if args.address and args.engine != "ray":
            raise ValueError("--address names a Ray cluster: it needs --engine ray")
        if args.engine == "ray":
            from affordkb.tasks.ray_pool import require_ray

            require_ray()
        if args.video:
            from affordkb.sim.video import require_writer

            require_writer()
        tasks = resolve_any(args.tasks)
        methods = resolve_methods(args.method or ["geometry,full"], args.ablate)
        disturb = tuple(d.strip() for d in args.disturb.split(",") if d.strip())
        _check_disturb(disturb)
        modes = [m.strip() for m in args.perception.split(",") if m.strip()]
        unknown = [m for m in modes if m not in ("perceived", "oracle")]
        if unknown or not modes:
            raise ValueError(f"--perception takes perceived, oracle or both (comma list), not {args.perception!r}")
        _check_libero(tasks, methods, disturb, modes, args)
        trials = runner.plan_trials(tasks, methods, args.trials, args.seed, disturb, modes, args.holding_force)
        recorded = runner.recorded(runner.load_results(out))
        before = sum(t.key in recorded for t in trials)
        print(f"affordkb run: {len(trials)} trials ({len(tasks)} tasks x {len(methods)} methods x {args.trials}"
              f"{f' x {len(modes)} perception modes' if len(modes) > 1 else ''}, perception {','.join(modes)}), "
              f"{before} already in {out / runner.RESULTS}, {args.workers} workers"
              f"{' (Ray actors)' if args.engine == 'ray' else ''}", file=sys.stderr)
        t0 = time.perf_counter()
        videos = runner.Videos(args.video, args.video_all, name_mode=len(modes) > 1) if args.video else None
        runner.run(trials, out, workers=args.workers, progress=not args.quiet, videos=videos, engine=args.engine,
                   address=args.address, allow_mixed=args.allow_mixed)
        took = time.perf_counter() - t0
        print(f"affordkb run: {len(trials) - before} trials in {took:.0f} s", file=sys.stderr)
        with open(out / "commands.txt", "a", encoding="utf-8") as f:  # what made the rows, for the report
            f.write(f"{command}  # {len(trials) - before} new trials in {took / 60:.1f} min\n")
        rows = runner.load_results(out)  # every run into OUT: the report covers them all
    rows = runner.latest_rows(rows)
    history = (out / "commands.txt").read_text().splitlines() if (out / "commands.txt").exists() else []
    files = report.write_report(rows, out, "\n".join(history) or command)
    errors = [r for r in rows if r.get("error")]
    if args.json:
        from affordkb.kb.answers_json import dumps

        print(dumps({"trials": len(rows), "errors": len(errors), "summary": _summary_rows(rows),
                     "report": [str(f) for f in files]}), file=getattr(args, "json_out", None) or sys.stdout)
    else:
        print(report.markdown(rows, command))
    print("wrote " + ", ".join(str(f) for f in files), file=sys.stderr)
    if errors:  # the run answered, but not for every trial: exit 1, as a goal that failed
        last = errors[-1]["error"]
        print(f"affordkb run: {len(errors)} of {len(rows)} trials ended in an error (the 'error' field of their rows "
              f"in {out / runner.RESULTS}; the report counts them as failures); the last: {last}", file=sys.stderr)
        return 1
    return 0


def _summary_rows(rows: list[dict]) -> list[dict]:
    """What `run --json` prints: the Summary of each (perception mode, task, method), then of each method over
    all its tasks (task "all"), as the report's tables count them."""
    import dataclasses

    from affordkb.tasks.metrics import overall, summarize

    out = []
    for mode in sorted({r.get("perception", "oracle") for r in rows}, key=lambda m: m != "perceived"):
        mine = [r for r in rows if r.get("perception", "oracle") == mode]
        summaries = list(summarize(mine).values())
        summaries += [overall(mine, m) for m in dict.fromkeys(r["method"] for r in mine)]
        out += [{"perception": mode, **dataclasses.asdict(x)} for x in summaries]
    return out


def _check_libero(tasks: list[str], methods, disturb, modes, args) -> None:
    """What LIBERO trials do not take yet, refused before anything runs."""
    from affordkb.tasks.libero import is_libero_name

    libero = [t for t in tasks if is_libero_name(t)]
    if not libero:
        return
    unsupported = [what for what, given in (("--disturb", disturb), ("--holding-force", args.holding_force),
                                            ("--perception oracle", "oracle" in modes),
                                            ("--ablate", bool(args.ablate)),
                                            ("--video", args.video)) if given]
    if unsupported:
        raise ValueError(f"LIBERO tasks ({', '.join(libero[:3])}{'...' if len(libero) > 3 else ''}) do not take "
                         f"{', '.join(unsupported)} yet: run them perceived, with --method only")


def _check_disturb(disturb: tuple[str, ...]) -> None:
    from affordkb.execution.disturbances import disturbance

    for name in disturb:
        disturbance(name)  # UnknownDisturbance (a LookupError: a user error) names the registered ones
