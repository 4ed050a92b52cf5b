"""The execution monitor on a real scene: MuJoCo physics, FCL risk (eq. 2), the store and SWI-Prolog's rules.

One clutter scene (seed 0; the push-and-replan test also on the seeds AFFORDKB_MONITOR_SEEDS lists,
e.g. "0,2,4"), the mug picked for pick-and-place. The push is the shortest shove that puts a neighbour
into the open fingers' approach to the planned grasp (execution.disturbances.push_into_path), so the tests follow
whatever grasp the planner prefers, and they assert what must hold of a replan, not one physics trajectory.
"""

from __future__ import annotations

import dataclasses
import os
import re

import numpy as np
import pytest

from affordkb.kb.namespace import AKB

pytestmark = pytest.mark.slow

OBJ = "mug0"
# Each other seed is one more MuJoCo scene with its offscreen renderer in the session: opt-in (see seeded).
SEEDS = [int(x) for x in os.environ.get("AFFORDKB_MONITOR_SEEDS", "0").split(",")]


@pytest.fixture(scope="module")
def scene(engine):
    from affordkb.pipeline import Pipeline

    p = Pipeline("clutter", engine=engine, encoder="lexical", perception="oracle")  # the monitor on true poses
    p.reset()
    p.perceive(target=OBJ)
    plan, _t, _c = p.plan("pick_and_place", OBJ, "full")
    assert plan.ranked
    return p, plan


def shove(p, plan, at_step: int):
    from affordkb.execution.disturbances import push_into_path

    push = push_into_path(p.env, OBJ, plan.best.pose, at_step=at_step, standoff=p.env.params.control.pregrasp_standoff)
    assert push is not None
    return push


def fresh(scene):
    p, plan = scene
    p.reset()
    p.perceive(target=OBJ)
    return p, plan


def watch_pick(p, m, plan) -> None:
    c = p.env.params.control
    m.set_pick(plan.best.pose, c.pregrasp_standoff, c.lift_height, plan.best.width)


def hand_at(record: dict, skill: str = "close"):
    """A step callback that notes the grip site at the first step of a skill (the fingers' close)."""
    def cb(skills, name):
        if name == skill and skill not in record:
            record[skill] = skills.current_pose().pos.copy()
    return cb


def test_no_trigger_without_a_push_and_few_writes(scene):
    p, plan = fresh(scene)
    seen: dict = {}
    r = p.execute(plan, callback=hand_at(seen))
    assert r.success, r.log
    assert r.triggers == [] and r.replans == 0 and r.attempts == 1
    m = p.monitors[0]
    assert m.steps == m.checked == r.steps > 50
    assert m.kb_seconds > 0 and len(m.step_kb_seconds) == m.checked
    # Held and lifted: the KB says the gripper holds the mug, so replan_needed/2 applies.
    assert p.engine.query(f"gripped({OBJ})", scene=p.scene)
    assert r.part == plan.best.part == r.planned_part
    assert np.linalg.norm(seen["close"] - plan.best.pose[:3, 3]) < 0.006
    # The KB heard of the steps where an edge moved, not of every step; each write is a handful of triples
    # (an edge's score and time, a new or dropped edge, the grip), never the scene again.
    assert 0 < len(m.writes) < m.checked / 2
    assert max(w.added + w.removed for w in m.writes) <= 5 * len(m.neighbours) + 2
    assert p.store.triples(p.scene) == p.writer.current
    assert (AKB.gripper0, AKB.holds, AKB[OBJ]) in p.writer.current


@pytest.fixture(params=SEEDS, ids=lambda seed: f"seed{seed}")
def seeded(request, scene, engine):
    """The clutter scene of a seed, picked as `scene` is: seed 0 is `scene` itself; another seed gets a scene
    id of its own (the engine is shared) and is closed after the test.

    Why opt-in: an environment freed (closed, or collected) while another one's GL context is current frees
    that other one's offscreen buffers, and its next render comes back empty, so every extra scene in a
    session risks a later test's perception."""
    from affordkb.pipeline import Pipeline
    from affordkb.sim.builtin import builtin_scene

    seed = request.param
    if seed == 0:
        yield fresh(scene)
        return
    layout, _target = builtin_scene("clutter", seed)
    p = Pipeline(f"clutter_seed{seed}", seed=seed, engine=engine, encoder="lexical", layout=layout, target=OBJ,
                 perception="oracle")
    p.reset()
    p.perceive(target=OBJ)
    plan, _t, _c = p.plan("pick_and_place", OBJ, "full")
    assert plan.ranked
    yield p, plan
    p.env.sim._render_context_offscreen.gl_ctx.make_current()  # free its GL buffers, not another scene's
    p.env.close()
    p.store.drop(p.scene)


def contacts_of_the_hand(seen: set):
    """A step callback that notes every contact of the hand, or of the mug it holds, with another object."""
    from affordkb.sim import measure

    def cb(skills, _name):
        seen.update((c.source, c.other) for c in measure.collisions(skills.env, target=OBJ, held=OBJ))
    return cb


SWAP = re.compile(r"attempt 1: replan \d+: grasp (\d+) on the \w+ \(was (\d+) on")


def test_push_into_the_path_triggers_a_replan_that_picks(seeded):
    from affordkb.execution.monitor import PICK_SKILLS
    from affordkb.sim import measure

    p, plan = seeded
    push = shove(p, plan, at_step=10)
    others = measure.DisplacementMonitor(p.env, exclude=(OBJ, push.neighbour))
    touched: set = set()
    r = p.execute(plan, disturbances=[push], callback=contacts_of_the_hand(touched))
    assert push.fired_at == 10
    # The shove put the neighbour in the path: the monitor stopped the pick before the grasp, for it.
    assert r.triggers, r.log
    t = r.triggers[0]
    assert (t.object, t.neighbour, t.held) == (OBJ, push.neighbour, False)
    assert t.risk > t.threshold == pytest.approx(0.8)
    assert t.step >= 10 and t.skill not in PICK_SKILLS[2:], t  # before the fingers close
    assert push.neighbour in t.reason and "tau_coll" in t.reason and f"{t.risk:.2f}" in t.reason
    assert any("monitor trigger" in line and push.neighbour in line for line in r.log)
    # A replan happened, and none took again the grasp it replaced: the monitor had flagged that path.
    swaps = [(int(a), int(b)) for a, b in SWAP.findall("\n".join(r.log))]
    assert 1 <= r.replans == len(swaps), r.log
    assert all(new != old for new, old in swaps), r.log
    # The pick then succeeded in that attempt: the mug is held and lifted, by a grasp other than the flagged.
    assert r.success and r.attempts == 1, r.log
    # (a later replan may come back to the first grasp once its path is clear again: the veto asks where things
    # are then, and each swap above left the grasp it replaced)
    assert r.grasp_id == swaps[-1][0] != swaps[-1][1]
    assert measure.grasp_held(p.env, OBJ)
    assert r.lifted_cm > 50 * p.env.params.control.lift_height  # more than half the lift
    # Nothing it must not touch was touched: no other object by the hand or the mug, no neighbour moved.
    assert f"akb:{OBJ}_{r.part}" not in plan.forbidden_parts
    assert touched == set(), touched
    assert others.displaced() == {}


def shove_next_to(p, gap: float, at_step: int):
    """A Push that leaves the mug's nearest movable neighbour `gap` (m, to 1 mm) from it, straight toward it."""
    from affordkb.execution.disturbances import Push
    from affordkb.geometry.bodies import body, min_distance
    from affordkb.geometry.object_geometry import part_hulls
    from affordkb.sim.poses import object_geometry

    def hulls(name):
        return body(name, part_hulls(object_geometry(p.env, name)))

    mug, here = hulls(OBJ), p.env.object_pose(OBJ)[0]
    movable = [n for n, o in p.env.objects.items() if n != OBJ and o.free_joint is not None]
    near = min(movable, key=lambda n: min_distance(mug, hulls(n)))
    b, d = hulls(near), here[:2] - p.env.object_pose(near)[0][:2]
    d /= np.linalg.norm(d)
    def after(r: float) -> float:  # the gap after a shove of r
        delta = np.eye(4)
        delta[:2, 3] = d * r
        b.move(delta)
        return min_distance(mug, b)

    lo, hi = 0.0, 0.01  # shove lengths that leave more than `gap`, and at most `gap`
    while after(hi) > gap:
        lo, hi = hi, 2 * hi
    while hi - lo > 1e-3:
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if after(mid) > gap else (lo, mid)
    return Push(near, at_step, offset=(float(d[0] * lo), float(d[1] * lo), 0.0))


def test_a_replan_never_takes_a_grasp_the_monitor_would_stop_again(scene):
    """A neighbour shoved to within the distance at which eq. 2 alone exceeds tau_coll (no path needed):
    the monitor stops every grasp of the mug, so the replan finds none, rather than take the flagged one
    again (or its like) and be stopped again, up to the replan limit."""
    from affordkb.kb.params import param

    p, plan = fresh(scene)
    gap = 0.5 * np.log(1 / param("tau_coll")) / param("lambda_d")  # half the distance where rho = tau_coll
    push = shove_next_to(p, gap, at_step=10)
    r = p.execute(plan, attempts=1, disturbances=[push])
    assert r.triggers and r.triggers[0].neighbour == push.neighbour, r.log
    assert not r.success and r.reason == "no acceptable grasp after replan", r.log
    assert r.replans == 1 and len(r.triggers) == 1, r.log
    assert any(re.search(r"replan 1 found no acceptable grasp \(\d+ the monitor would stop again\)", line)
               for line in r.log), r.log


def test_a_veto_keeps_the_vetoed_grasp_from_the_rules(scene):
    p, plan = fresh(scene)
    flagged = plan.best.id
    new, _t, _c = p.plan("pick_and_place", OBJ, "full", veto=lambda c: ["box0"] if c.id == flagged else [])
    assert new.ranked and new.best.id != flagged and flagged not in {c.id for c in new.ranked}
    assert new.reasons[flagged] == "flagged(box0)" and new.rejected["flagged"] == 1
    # Not the full method's path check alone: a method that trusts a static check is kept from it too.
    geo, _t, _c = p.plan("pick_and_place", OBJ, "geometry", veto=lambda c: ["box0"])
    assert geo.ranked == [] and geo.rejected["flagged"] >= 1


def test_kb_gets_only_changed_risk_edges(scene):
    from affordkb.sim.skills import Skills

    p, plan = fresh(scene)
    m = p.monitor(OBJ)
    watch_pick(p, m, plan)
    sk = Skills(p.env)
    before = p.store.triples(p.scene)
    assert m(sk, "pregrasp") is False
    after = p.store.triples(p.scene)
    assert len(m.writes) == 1
    changed = (after - before) | (before - after)
    assert changed and len(changed) == m.writes[0].added + m.writes[0].removed
    risk_nodes = {s for s, _p, o in after | before if o == AKB.CollisionRisk}
    assert {s for s, _p, _o in changed} <= risk_nodes  # nothing but risk edges
    # Nothing moved: the next step writes nothing, and still asks the rules.
    kb_calls = len(m.step_kb_seconds)
    assert m(sk, "pregrasp") is False
    assert len(m.writes) == 1 and p.store.triples(p.scene) == after and len(m.step_kb_seconds) == kb_calls + 1
    # The store holds what the monitor scored (to the tolerance), and what the scene writer thinks it holds.
    rows = p.engine.query(f"collision_risk({OBJ}, T, R)", scene=p.scene).rows
    kb = {str(r["T"]).split("#")[-1]: r["R"] for r in rows}
    assert kb.keys() == {e.target for e in m.last_edges}
    assert all(abs(kb[e.target] - e.risk) <= m.tol + 1e-3 for e in m.last_edges)
    assert p.store.triples(p.scene) == p.writer.current


def test_pose_noise_moves_the_perceived_risk(scene):
    from affordkb.execution.disturbances import PoseNoise
    from affordkb.sim.skills import Skills

    p, plan = fresh(scene)
    sk = Skills(p.env)
    risks = {}
    for label, noise in (("clean", None), ("noisy", PoseNoise(0.01, 2.0, seed=1))):
        m = p.monitor(OBJ, noise=noise)
        watch_pick(p, m, plan)
        xs = []
        for _ in range(20):
            m(sk, "pregrasp")
            xs.append(max(e.risk for e in m.last_edges))
        risks[label] = np.array(xs)
    assert np.ptp(risks["clean"]) == 0.0  # the same state scores the same
    assert np.std(risks["noisy"]) > 0.01


def test_arm_error_shifts_the_grasp(scene):
    from affordkb.execution.disturbances import ArmError

    p, plan = fresh(scene)
    seen: dict = {}
    err = ArmError(0.015, seed=2)
    r = p.execute(plan, attempts=1, monitor=False, callback=hand_at(seen, "approach"), disturbances=[err])
    # The first approach step starts at the pre-grasp, where nothing touches the hand yet: the arm
    # stands where the error sent it, not where the plan put the pre-grasp.
    pre = plan.best.pose[:3, 3] - p.env.params.control.pregrasp_standoff * plan.best.pose[:3, 2]
    off = seen["approach"] - pre
    assert np.linalg.norm(off - err.offset) < 0.006, (off, err.offset, r.log)
    assert np.linalg.norm(off) > 0.009  # beyond the 6 mm the pose tolerance allows without an error
    assert r.triggers == [] and p.monitors == []


def test_carry_places_the_held_mug(scene):
    p, plan = fresh(scene)
    assert p.execute(plan).success
    goal = np.array([-0.12, -0.04, p.layout.table_top])  # clear: 6 cm and more from the others
    out = p.carry(OBJ, lambda sk: sk.place_object(OBJ, goal))
    assert out.ok, out
    assert out.detail["replans"] == 0 and out.detail["triggers"] == []
    assert np.linalg.norm(p.env.object_pose(OBJ)[0][:2] - goal[:2]) < 0.03
    assert not p.engine.query(f"gripped({OBJ})", scene=p.scene)  # let go: the KB no longer says held


def test_a_neighbour_pushed_onto_the_drop_spot_stops_the_carry(scene):
    from affordkb.execution.disturbances import Push

    p, plan = fresh(scene)
    assert p.execute(plan).success
    goal = np.array([-0.12, -0.04, p.layout.table_top])
    box = p.env.object_pose("box0")[0]
    push = Push("box0", at_step=p.skills.steps + 5, offset=(goal[0] + 0.025 - box[0], goal[1] - 0.015 - box[1], 0.0))
    out = p.carry(OBJ, lambda sk: sk.place_object(OBJ, goal), max_replans=1, disturbances=[push])
    trig = out.detail["triggers"]
    assert out.reason.name == "ABORTED" and out.detail["replans"] == 1 and len(trig) == 2, out
    assert all(t.held and t.neighbour == "box0" and t.risk > t.threshold for t in trig)
    # The replan rose to the safe height before trying again; the mug is still held, above the box.
    assert p.engine.query(f"gripped({OBJ})", scene=p.scene)
    assert p.env.object_pose(OBJ)[0][2] > p.env.object_pose("box0")[0][2] + 0.05


def test_push_moves_the_neighbour_once_and_every_thins_the_checks(scene):
    from affordkb.execution.disturbances import Push
    from affordkb.sim.skills import Skills

    p, _plan = fresh(scene)
    before = p.env.object_pose("box0")[0]
    push = Push("box0", at_step=0, offset=(0.0, -0.02, 0.0))  # away from the others, to the table's edge
    sk = Skills(p.env)
    push(sk, "pregrasp")
    push(sk, "pregrasp")
    assert np.allclose(p.env.object_pose("box0")[0] - before, (0.0, -0.02, 0.0), atol=1e-6)
    m = p.monitor(OBJ, every=3)
    for _ in range(9):
        m(sk, "pregrasp")
    assert (m.steps, m.checked) == (9, 3)


def test_push_into_path_finds_a_shove_the_monitor_sees(scene):
    from affordkb.sim.skills import Skills

    p, plan = fresh(scene)
    push = shove(p, plan, at_step=0)
    assert push.neighbour != OBJ and 0 < np.linalg.norm(push.offset) <= 0.12
    m = p.monitor(OBJ)
    watch_pick(p, m, plan)
    sk = Skills(p.env)
    m(sk, "approach")
    assert not any(e.trajectory for e in m.last_edges)  # the planned path is clear ...
    push(sk, "approach")
    m(sk, "approach")
    hit = {e.target: e for e in m.last_edges}[push.neighbour]
    assert hit.trajectory  # ... until the shove puts the neighbour in it


def test_preparation_runs_after_each_reset_and_its_failure_fails_the_attempt(scene):
    from affordkb.sim.skills import Outcome, Reason

    p, plan = fresh(scene)
    calls = []

    def prepare(skills):
        calls.append(skills.steps)
        return Outcome("open_door", Reason.NOT_MOVED)

    # The first attempt fails on purpose (an unreachable grasp): the second resets, prepares, and stops.
    bad = dataclasses.replace(plan.best, pose=plan.best.pose.copy())
    bad.pose[:3, 3] += (0.0, 0.0, -0.2)  # 20 cm into the table
    two = dataclasses.replace(plan, ranked=[bad, plan.best])
    r = p.execute(two, attempts=2, prepare=prepare, monitor=False)
    assert calls == [0] and not r.success
    assert r.reason == "preparation failed: the joint did not reach its target"
    assert r.log[-1] == "attempt 2: preparation open_door failed: the joint did not reach its target"


def test_after_a_reset_the_monitor_is_made_on_the_scene_the_preparation_leaves(scene):
    """A monitor made before the preparation would start its tracker on the scene as the reset left it: a bowl in
    a drawer the reset closed is not seen, and the monitor has no pose of the object it watches."""
    from affordkb.sim.skills import Outcome, Reason

    p, plan = fresh(scene)
    order = []

    class Watcher:
        def planned(self, plan):
            pass

        def watch(self, mon):
            order.append("monitor")
            return mon

    def prepare(skills):
        order.append("prepare")
        return Outcome("open_door", Reason.OK)

    bad = dataclasses.replace(plan.best, pose=plan.best.pose.copy())
    bad.pose[:3, 3] += (0.0, 0.0, -0.2)  # 20 cm into the table: the first attempt fails
    p.watchers.append(Watcher())
    try:
        p.execute(dataclasses.replace(plan, ranked=[bad, plan.best]), attempts=2, prepare=prepare)
    finally:
        p.watchers.pop()
    assert order[:3] == ["monitor", "prepare", "monitor"]
