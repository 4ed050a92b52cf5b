"""Scenes for perception tests, rendered by the real simulator."""

from __future__ import annotations

import dataclasses

import pytest

from affordkb.sim.params import ROBOT_BASE


def stacked(base: str, top: str, how: str = "on", seed: int = 0, top_dims: dict | None = None):
    """A layout with `top` standing on `base` (how="on") or in its interior region (how="in")."""
    from affordkb.objects import make_object
    from affordkb.objects.facts import object_facts
    from affordkb.sim.scene import Placement, SceneBuilder

    b = SceneBuilder(seed=seed)
    base_name = b.add(base, xy=(0.0, 0.0), yaw=0.0)
    layout = b.build()
    bp = layout.placement(base_name)
    bf = object_facts(layout.model(base_name))
    model = make_object(top, f"{top.lower()}0", seed=seed, dims=top_dims)
    tf = object_facts(model)
    if how == "on":
        floor = bp.pos[2] + bf.bbox_hi[2]
    else:
        floor = bp.pos[2] + layout.model(base_name).regions[0].lo[2]
    pos = (bp.pos[0], bp.pos[1], floor - tf.bbox_lo[2] + 0.002)
    return dataclasses.replace(layout, models=layout.models + (model,),
                               placements=layout.placements + (Placement(model.name, pos, (1, 0, 0, 0), base_name),))


def render(layout, camera: str = "agentview", settle: int = 30, time: float = 0.0):
    from affordkb.perception.sources import frame_from_sim
    from affordkb.sim.camera import Cameras
    from affordkb.sim.env import make_env

    env = make_env(layout)
    env.settle(settle)
    return env, frame_from_sim(Cameras(env).render(camera), time=time)


@pytest.fixture(scope="session")
def kb():
    from affordkb.kb.store import knowledge_graph

    return knowledge_graph()


@pytest.fixture(scope="session")
def builder(kb):
    from affordkb.perception.scene_graph import SceneGraphBuilder

    return SceneGraphBuilder(kb, detector="sim", encoder="auto", robot_base=ROBOT_BASE)


@pytest.fixture(scope="session")
def scenes():
    """The scene helpers of this folder: scenes.stacked(...), scenes.render(...)."""
    import types

    return types.SimpleNamespace(stacked=stacked, render=render)
