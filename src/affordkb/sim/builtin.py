"""The built-in scenes, by name: what `affordkb scene` and the perception report use."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from affordkb.objects import make_object
from affordkb.objects.facts import object_facts
from affordkb.sim.scene import Placement, SceneBuilder, SceneLayout, clutter_scene, single_object_scene


def stacked_scene(base: str, top: str, how: str = "on", seed: int = 0, top_dims: dict | None = None) -> SceneLayout:
    """`top` standing on `base` (how="on") or in its first interior region (how="in"), at the table's centre."""
    if how not in ("on", "in"):
        raise ValueError(f"how must be 'on' or 'in', got {how!r}")
    b = SceneBuilder(seed=seed)
    base_name = b.add(base, xy=(0.0, 0.0), yaw=0.0)
    layout = b.build()
    bp, bm = layout.placement(base_name), layout.model(base_name)
    model = make_object(top, f"{top.lower()}0", seed=seed, dims=top_dims)
    if how == "on":
        floor = bp.pos[2] + object_facts(bm).bbox_hi[2]
    else:
        if not bm.regions:
            raise ValueError(f"{base} has no interior region to put {top} in")
        floor = bp.pos[2] + bm.regions[0].lo[2]
    # Drop from 2 mm above the support, as the builder does for the table.
    pos = (bp.pos[0], bp.pos[1], floor - object_facts(model).bbox_lo[2] + 0.002)
    layout = dataclasses.replace(layout, models=layout.models + (model,),
                                 placements=layout.placements + (Placement(model.name, pos, (1, 0, 0, 0), base_name),))
    return layout.with_told_on(model.name, base_name, model.category)


def kitchen_scene(seed: int = 0) -> SceneLayout:
    """A microwave at the back; a mug, a knife, a wine bottle, a bowl and a can in front of it."""
    b = SceneBuilder(seed=seed)
    b.add_fixture("Microwave", xy=(0.12, 0.22), yaw=0.0)
    for cat, region in (("Mug", "center"), ("Knife", "right"), ("WineBottle", "left"), ("Bowl", "front"),
                        ("Can", "center")):
        b.add(cat, region=region)
    return b.build()


SCENES: dict[str, tuple[Callable[[int], SceneLayout], str | None]] = {
    # name: (layout from a seed, the object a task would grasp)
    "clutter": (lambda seed: clutter_scene("Mug", seed=seed), "mug0"),
    "clutter-bottle": (lambda seed: clutter_scene("WineBottle", seed=seed), "winebottle0"),
    "mug-on-plate": (lambda seed: stacked_scene("Plate", "Mug", "on", seed=seed), "mug0"),
    "bowl-in-basket": (lambda seed: stacked_scene("Basket", "Bowl", "in", seed=seed), "bowl0"),
    "kitchen": (kitchen_scene, "mug0"),
    "bottle": (lambda seed: single_object_scene("Bottle", seed=seed, xy=(0.0, 0.0)), "bottle0"),
    "knife": (lambda seed: single_object_scene("Knife", seed=seed, xy=(0.0, 0.0)), "knife0"),
    "mug": (lambda seed: single_object_scene("Mug", seed=seed, xy=(0.0, 0.0)), "mug0"),
}


def builtin_scene(name: str, seed: int = 0) -> tuple[SceneLayout, str | None]:
    """A built-in scene's layout and target; a KeyError lists the names."""
    if name not in SCENES:
        raise KeyError(f"no built-in scene {name!r}; scenes: {', '.join(SCENES)}")
    make, target = SCENES[name]
    return make(seed), target
