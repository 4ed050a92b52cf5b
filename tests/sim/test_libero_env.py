"""LIBERO's own environments (sim.libero): installed by `make libero`, its init states, its floor scenes, and
what our cameras and knowledge base make of its objects."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from affordkb.sim.libero import categories
from affordkb.sim.libero.install import benchmark_root, config_dir, link_assets, require

MAIN_SUITES = ("libero_spatial", "libero_object", "libero_goal", "libero_10")


def test_installed_with_assets_where_libero_looks_and_a_config_it_reads():
    require()
    link = link_assets()
    assert link == benchmark_root() / "assets"
    assert (link / "scenes" / "libero_tabletop_base_style.xml").is_file()
    from affordkb.sim.libero.install import activate

    activate()
    text = (config_dir() / "config.yaml").read_text()
    assert f"init_states: {benchmark_root() / 'init_files'}" in text


def _env(slug: str):
    from affordkb.sim.libero.env import LiberoEnv
    from affordkb.tasks.libero import task_by_slug

    task = task_by_slug(slug)
    env = LiberoEnv(task.bddl)
    env.reset()
    return task, env


@pytest.mark.slow
@pytest.mark.parametrize("slug", ["libero_spatial:0", "libero_object:0"])  # a tabletop and a floor scene
def test_a_trials_initial_state_is_libero_s_own(slug):
    task, env = _env(slug)
    try:
        states = task.init_states()
        assert states.shape[0] == 50  # LIBERO ships 50 fixed initial states per task
        env.set_init_state(states[3])
        assert np.array_equal(env.state(), states[3])
    finally:
        env.close()


@pytest.mark.slow
def test_the_camera_sees_libero_s_objects_by_their_names_and_not_the_floor():
    from affordkb.sim.camera import Cameras

    task, env = _env("libero_object:0")
    try:
        env.set_init_state(task.init_states()[0])
        frame = Cameras(env, 128, 128).render("agentview")
        seen = {frame.object_names[i] for i in np.unique(frame.object_ids) if i}
        assert {"alphabet_soup_1", "basket_1"} <= seen
        assert "floor_1" not in env.object_ids  # the support: the plane the robot fits, not an object
        assert env.labels()["alphabet_soup_1"] == "alphabet soup"
        assert env.object_categories()["basket_1"] == "Basket"
    finally:
        env.close()


def _main_suite_categories() -> set[str]:
    from affordkb.tasks.bddl import load_bddl
    from affordkb.tasks.libero import suite_tasks

    out = set()
    for suite in MAIN_SUITES:
        for t in suite_tasks(suite):
            spec = load_bddl(t.bddl)
            out |= set(spec.objects.values()) | set(spec.fixtures.values())
    return out


def test_the_knowledge_base_knows_every_object_of_the_four_main_suites():
    from rdflib import RDFS, URIRef

    from affordkb.kb.namespace import AKB
    from affordkb.kb.store import knowledge_graph

    cats = _main_suite_categories()
    assert len(cats) >= 30
    unknown = sorted(c for c in cats if c not in categories.known())
    assert not unknown, f"LIBERO categories kb/libero.ttl does not map: {unknown}"
    kb = knowledge_graph()
    for c in cats:
        cls = URIRef(AKB[categories.known()[c]])
        assert (cls, RDFS.subClassOf * "+", AKB.PhysicalObject) in kb or cls == AKB.PhysicalObject, c
        assert set(kb.objects(cls, AKB.typicalPart)) or any(
            kb.objects(sup, AKB.typicalPart) for sup in kb.transitive_objects(cls, RDFS.subClassOf)), c


@pytest.mark.parametrize("encoder", ["lexical", "sentence"])
def test_the_grounding_reads_each_libero_label_as_its_class(encoder):
    from affordkb.kb.store import knowledge_graph
    from affordkb.perception.grounding import Grounder

    g = Grounder(knowledge_graph(), encoder=encoder)
    for name in sorted(_main_suite_categories()):
        cls, _label = categories.class_of(name)
        best = g.best(name.replace("_", " "), "category")
        assert best is not None and str(best.term).endswith("#" + cls), (name, best)


def test_an_unknown_libero_object_is_a_physical_object_with_a_warning(caplog):
    with caplog.at_level(logging.WARNING, logger="affordkb.sim.libero.categories"):
        assert categories.class_of("porcelain_teapot_9") == ("PhysicalObject", "physical object")
    assert "porcelain_teapot_9" in caplog.text


@pytest.mark.slow
def test_the_stove_s_knob_is_perceived_as_the_part_turning_it_on_takes():
    from affordkb.kb.goals import Var, goal
    from affordkb.perceived_scene import PerceivedScene
    from affordkb.perception.detectors.sim import SimDetector
    from affordkb.perception.sources import frame_from_sim
    from affordkb.sim.camera import Cameras

    task, env = _env("libero_goal:7")
    try:
        env.set_init_state(task.init_states()[0])
        frame = Cameras(env, 256, 256).render("agentview")
        assert ("flat_stove_1", "knob") in set(frame.part_names.values())
        scene = PerceivedScene("t_libero_knob")
        graph = scene.perceive_frame(frame_from_sim(frame), detector=SimDetector(anonymous=True, labels=env.labels()))
        [stove] = [o.name for o in graph.objects if str(o.category).endswith("#Stove")]
        rows = scene.engine.query(goal("grasp_part", "turning on", stove, Var("P")), scene=scene.scene).rows
        assert [str(r["P"]) for r in rows] == [f"https://w3id.org/affordkb#{stove}_knob"]
    finally:
        env.close()


@pytest.mark.slow
def test_a_seeded_reset_stands_the_fixtures_in_the_same_place():
    """LIBERO's reset places the fixtures by numpy's global generator and an init state does not move them: seeded,
    a trial's cabinet stands where it stood the last time that trial ran."""
    from affordkb.sim.libero.env import LiberoEnv
    from affordkb.tasks.libero import task_by_slug

    task = task_by_slug("libero_goal:0")
    env = LiberoEnv(task.bddl)
    try:
        where = []
        for seed in (7, 8, 7):
            env.reset(seed=seed)
            env.set_init_state(task.init_states()[0])
            where.append(env.sim.data.body_xpos[env.body_ids["wooden_cabinet_1"]].copy())
        assert np.array_equal(where[0], where[2])
        assert not np.array_equal(where[0], where[1])  # another seed, another place: the seed is what decides
    finally:
        env.close()
