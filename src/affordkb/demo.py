"""The main job: "pour with the mug" in a cluttered scene, from perception to the Panda's pick."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from datetime import datetime
from pathlib import Path

from affordkb.kb.explain import show
from affordkb.kb.goals import Var, goal


def step(n: int, text: str) -> None:
    print(f"\n[{n}] {text}", flush=True)


@contextmanager
def recording(pipe, path: str | Path | None, caption: Callable[[], str] = lambda: "") -> Iterator:
    """Records the control steps of `pipe`'s scene in the block into the MP4 `path` (None: nothing is recorded,
    nothing rendered; yields None). The plans the pipeline makes and the monitors it makes in the block are shown
    (a plan made before the block: :meth:`~affordkb.sim.video.Recorder.planned`); the last frame holds
    `caption()`. See :mod:`affordkb.sim.video`."""
    if path is None:
        yield None
        return
    from affordkb.sim.video import Recorder

    if pipe.env is None:
        pipe.reset()
    rec = Recorder(pipe.env, path, camera=pipe.camera)
    pipe.watchers.append(rec)  # the executive's monitors and replans, for this block only
    done = False
    try:
        yield rec
        done = True
    finally:
        pipe.watchers.remove(rec)
        # After an exception the video ends at its last frame: a render now could hide what went wrong.
        rec.close(caption() if done else "", last_frame=done)


def run_demo(instruction: str = "pour with the mug", scene: str = "clutter", seed: int = 0,
             out_dir: str | Path = "runs", execute: bool = True, encoder: str = "auto",
             perception: str = "perceived", video: str | Path | None = None) -> int:
    """The main job, printed step by step into a run folder; `video` is an MP4 file to record the Panda's pick
    into (None: none). 0 when the pick holds (or nothing was executed), else 1."""
    t_start = time.perf_counter()
    from affordkb.grasp.draw import draw_grasps
    from affordkb.kb.params import param
    from affordkb.perception.draw import draw
    from affordkb.pipeline import Pipeline
    from affordkb.regrasp import pick_in_place, plan_turn

    run = Path(out_dir) / f"demo-{datetime.now().strftime('%Y%m%d-%H%M%S')}"
    run.mkdir(parents=True, exist_ok=True)
    print(f"affordkb demo: \"{instruction}\" in the built-in scene {scene!r} (seed {seed}, perception {perception}); "
          f"run folder {run}")

    step(1, "knowledge base: SWI-Prolog with the rules, the ontology and kb/ loaded")
    p = Pipeline(scene, seed=seed, encoder=encoder, perception=perception)
    print(f"  grounding encoder {p.builder.grounder.encoder_name}, detector {p.builder.detector.name}")

    step(2, "language: the instruction grounded onto the ontology")
    ins = p.builder.grounder.instruction(instruction)
    if ins.task is None or ins.category is None:
        print(f"  could not ground a task and an object in {instruction!r}: task {ins.task}, object {ins.category}")
        return 1
    print(f"  task {ins.task}; object {ins.category}" + (f"; part {ins.part}" if ins.part else ""))

    step(3, f"simulation and perception: {len(p.layout.models)} objects settle, the {p.camera} camera renders")
    p.reset()
    graph = p.perceive()
    print(f"  {len(graph.objects)} objects detected, {graph.triplets()} scene-graph triplets, "
          f"{len(p.store.triples(scene))} RDF triples in the scene graph")
    obj = p.find(ins.category.term)
    graph = p.perceive(target=obj, time_s=0.05)  # the risk edges from the object to grasp
    for e in sorted(graph.risks, key=lambda e: -e.risk)[:4]:
        print(f"  collision risk {e.source} -> {e.target}: {e.risk:.2f} at {e.distance * 100:.1f} cm")
    draw(p.frame, graph, run / "scene_graph.png", title=f"{scene}: {len(graph.objects)} objects")
    (run / "scene.ttl").write_text(p.store.export(scene))

    step(4, f"knowledge: which part of {obj} to grasp for {show(ins.task.term)}")
    for rule in ("grasp_part", "forbidden_part"):
        rows = p.engine.query(goal(rule, str(ins.task.term), obj, Var("P")), scene=scene).rows
        shown = f"{rule}({show(ins.task.term)}, {obj}, P)"  # as a user reads it: the task's short name
        print(f"  ?- {shown}.  " + (", ".join(f"P = {show(r['P'])}" for r in rows) or "false."))

    step(5, "grasp planning: antipodal candidates, eq. 3 stability, FCL collision checks, Prolog's choice")
    plan, target, _checker = p.plan(str(ins.task.term), obj, "full")
    print("  " + plan.summary().replace("\n", "\n  "))
    print(f"  sampling + scoring + collision checks {plan.timings['sample_score_check']:.0f} ms, "
          f"reasoning {plan.timings['reason']:.0f} ms")
    if plan.best is not None:
        draw_grasps(plan, target, run / "grasps.png")
        print("  why this grasp (explain/2):")
        print("    " + "\n    ".join(plan.explanation.splitlines()[:40]))
    (run / "plan.json").write_text(json.dumps(plan.to_dict(), indent=2))
    turn = None
    if plan.best is None:
        step(5, f"no grasp of the {', '.join(show(x) for x in plan.grasp_parts) or 'part'} is acceptable where "
                f"{obj} stands: turn it first?")
        turn, why = plan_turn(p, str(ins.task.term), obj, "full")
        if turn is None:
            print(f"  no: {why}")
        else:
            print(f"  {turn.summary()} ({why})")
            print("  why it may be turned (explain/2):")
            print("    " + "\n    ".join(turn.explanation.splitlines()[:40]))

    result = None
    if execute:
        step(6, "execution: the Panda picks with the ranked grasps until one holds")
        with recording(p, video, lambda: "success" if result.success else f"failed: {result.reason}") as rec:
            task, turned, stopped = str(ins.task.term), 0, None
            while turn is not None:
                plan, stopped = _turn_then_plan(p, turn, task, obj, rec, first=not turned)
                turned += 1
                if stopped is not None or plan.best is not None or turned == int(param("max_turns")):
                    break
                turn, why = plan_turn(p, task, obj, "full")  # still walled in: turn again from where it is
                print(f"  turn again? {turn.summary() if turn else 'no'} ({why})")
            if rec is not None:
                rec.planned(plan)
            if stopped is not None:
                result = stopped
            elif not turned:
                result = p.execute(plan)
            else:
                result = pick_in_place(p, plan, int(param("turned_pick_attempts")), replan=lambda: _look(p, task, obj))
        if rec is not None:
            print(f"  video {video}: {rec.frames} frames at {rec.fps:g} per second, {rec.p.width}x{rec.p.height}")
        for line in result.log:
            print(f"  {line}")
        # The robot's "held" is its hand's feel (width and force); the verdict printed is the judge's, who sees
        # whether both pads touch the object after the fact.
        from affordkb.sim.measure import grasp_held
        from affordkb.sim.oracle import outside

        with outside("the judge: the demo's verdict"):
            judged = result.success and grasp_held(p.env, p.env.true_name(obj))
        if judged:
            print(f"  success: held by the {result.part}, lifted {result.lifted_cm:.1f} cm, slip "
                  f"{result.slip_mm:.1f} mm / {result.slip_deg:.1f} deg, grip force {result.grip_force:.1f} N")
        elif result.success:
            print(f"  failed: the hand felt a hold, but the object is not between the pads (lifted "
                  f"{result.lifted_cm:.1f} cm, slip {result.slip_mm:.1f} mm)")
        else:
            print(f"  failed: {result.reason}")
        (run / "outcome.json").write_text(json.dumps({**result.__dict__, "judged_held": judged}, indent=2,
                                                     default=str))
    elif video is not None:
        print(f"\nno video: nothing was executed (--no-execute), so {video} was not written")
    print(f"\ndone in {time.perf_counter() - t_start:.0f} s; wrote {', '.join(sorted(f.name for f in run.iterdir()))} "
          f"in {run}")
    return 0 if (result is None or judged) else 1


def _turn_then_plan(p, turn, task: str, obj: str, rec, first: bool):
    """Turn the object (regrasp.execute_turn), look again and plan the task's grasp on what is seen now. Returns
    (the plan, None), or (the plan before, a failed Execution) when the set-down failed or the object is not seen
    after the turn: the demo stops there."""
    from affordkb.execution.executive import Execution
    from affordkb.perception.frame import NotPerceived
    from affordkb.regrasp import execute_turn

    if rec is not None:
        rec.planned(turn.via)
    picked, down = execute_turn(p, turn, first=first)
    for line in picked.log:
        print(f"  turning: {line}")
    if down is not None and not down.ok:
        why = f"the turn's set-down failed: {down.reason.value}"
        return turn.via, Execution(False, picked.attempts, None, None, why, log=[f"turning: {why}"])
    if down is None:
        print(f"  turning failed: {picked.reason}; planning where it is")
        if p.skills is not None:
            p.retreat(p.skills)
    else:
        print(f"  set down turned by {math.degrees(turn.angle):+.0f} deg; looking again")
    try:
        plan = _look(p, task, obj)
    except NotPerceived as e:
        return turn.via, Execution(False, picked.attempts, None, None, f"{obj} not perceived after the turn",
                                   log=[f"looking after the turn: {e}"])
    print("  " + plan.summary().replace("\n", "\n  "))
    return plan, None


def _look(p, task: str, obj: str):
    """Look again from where things stand and plan the task's grasp of ``obj`` on what is seen."""
    p.perceive()
    p.perceive(target=obj, time_s=float(p.env.sim.data.time))
    plan, _target, _checker = p.plan(task, obj, "full")
    return plan
