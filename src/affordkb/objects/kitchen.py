"""Kitchen objects: mug, cup, bottles, bowl, plate, can, butter, cookie box, cutting board.

Every model's frame has its origin at the centre of its bottom face, z up; handles point along +x.
"""

from __future__ import annotations

from affordkb.objects.containers import lidded_box
from affordkb.objects.model import ObjectModel, Part, Region
from affordkb.objects.registry import Kit, register
from affordkb.objects.shapes import FOOT, box, cylinder, foot, ring

WALL = 0.005  # wall thickness of hollow vessels
FLOOR = 0.008


def _vessel_region(r: float, h: float) -> Region:
    inner = r - WALL
    return Region("inside", (-inner, -inner, FLOOR), (inner, inner, h))


@register("Mug", radius=(0.030, 0.034), height=(0.080, 0.100), handle_reach=(0.028, 0.034),
          handle_height=(0.050, 0.060), handle_bar=(0.009, 0.011))
def mug(k: Kit) -> ObjectModel:
    r, h = k["radius"], k["height"]
    reach, hh, bar = k["handle_reach"], k["handle_height"], k["handle_bar"]
    body = foot(r) + [cylinder(0, 0, FOOT, r, FLOOR - FOOT)] + ring(r, WALL, h - FLOOR, FLOOR)
    z_lo = h / 2 - hh / 2
    x_in = r - WALL / 2  # the bars start inside the wall so the handle is joined to it
    x_out = r + reach
    handle = [
        box((x_in + x_out) / 2, 0, z_lo + bar / 2, x_out - x_in, bar, bar),
        box((x_in + x_out) / 2, 0, z_lo + hh - bar / 2, x_out - x_in, bar, bar),
        box(x_out - bar / 2, 0, z_lo + hh / 2, bar, bar, hh),
    ]
    return k.model(
        [
            Part("body", "Body", k.mat("ceramic"), tuple(body)),
            Part("handle", "Handle", k.mat("ceramic"), tuple(handle)),
        ],
        symmetry="mirror",
        regions=(_vessel_region(r, h),),
    )


@register("Cup", radius=(0.030, 0.036), height=(0.080, 0.110))
def cup(k: Kit) -> ObjectModel:
    r, h = k["radius"], k["height"]
    rim_h = 0.01
    body = foot(r) + [cylinder(0, 0, FOOT, r, FLOOR - FOOT)] + ring(r, WALL, h - FLOOR - rim_h, FLOOR)
    rim = ring(r, WALL, rim_h, h - rim_h)
    return k.model(
        [
            Part("body", "Body", k.mat("plastic"), tuple(body)),
            Part("rim", "Rim", k.mat("plastic"), tuple(rim)),
        ],
        symmetry="rotational",
        regions=(_vessel_region(r, h),),
    )


def _bottle(k: Kit, material: str) -> ObjectModel:
    r, h, rn, hn = k["radius"], k["height"], k["neck_radius"], k["neck_height"]
    shoulder = 0.02
    body = foot(r) + [cylinder(0, 0, FOOT, r, h - FOOT), cylinder(0, 0, h, (r + rn) / 2, shoulder)]
    neck = [cylinder(0, 0, h + shoulder, rn, hn)]
    return k.model(
        [
            Part("body", "Body", k.mat(material), tuple(body)),
            Part("neck", "Neck", k.mat(material), tuple(neck)),
        ],
        symmetry="rotational",
    )


@register("Bottle", radius=(0.030, 0.034), height=(0.140, 0.180), neck_radius=(0.011, 0.014),
          neck_height=(0.050, 0.070))
def bottle(k: Kit) -> ObjectModel:
    return _bottle(k, "plastic")


@register("WineBottle", radius=(0.033, 0.036), height=(0.180, 0.200), neck_radius=(0.012, 0.014),
          neck_height=(0.070, 0.090))
def wine_bottle(k: Kit) -> ObjectModel:
    return _bottle(k, "bottle_glass")


@register("Bowl", radius=(0.060, 0.075), height=(0.045, 0.060))
def bowl(k: Kit) -> ObjectModel:
    r, h = k["radius"], k["height"]
    rim_h = 0.01
    # Only the foot touches the table: a ring of 20 boxes on it would make 80 contacts.
    lift = 2 * FOOT
    floor = cylinder(0, 0, FOOT, r - WALL, FLOOR - FOOT)  # reaches into the wall: no gap at the edge
    body = [*foot(r * 0.7), floor, *ring(r, 2 * WALL, h - rim_h - lift, lift, n=20)]
    rim = ring(r, 2 * WALL, rim_h, h - rim_h, n=20)
    return k.model(
        [
            Part("body", "Body", k.mat("ceramic"), tuple(body)),
            Part("rim", "Rim", k.mat("ceramic"), tuple(rim)),
        ],
        symmetry="rotational",
        regions=(Region("inside", (-r + 2 * WALL, -r + 2 * WALL, FLOOR), (r - 2 * WALL, r - 2 * WALL, h)),),
    )


@register("Plate", radius=(0.090, 0.115), thickness=(0.008, 0.012))
def plate(k: Kit) -> ObjectModel:
    r, t = k["radius"], k["thickness"]
    rim = ring(r, 0.008, 0.012, 2 * FOOT, n=24)  # held clear of the table, which only the foot touches
    return k.model(
        [
            Part("body", "Body", k.mat("ceramic"), (*foot(r * 0.8), cylinder(0, 0, FOOT, r - 0.006, t - FOOT))),
            Part("rim", "Rim", k.mat("ceramic"), tuple(rim)),
        ],
        symmetry="rotational",
        regions=(Region("top", (-r + 0.01, -r + 0.01, t), (r - 0.01, r - 0.01, t + 0.1)),),
    )


@register("Can", radius=(0.030, 0.034), height=(0.100, 0.125))
def can(k: Kit) -> ObjectModel:
    r, h = k["radius"], k["height"]
    lid_h = 0.004
    return k.model(
        [
            Part("body", "Body", k.mat("filled_can"), (*foot(r), cylinder(0, 0, FOOT, r, h - lid_h - FOOT))),
            Part("lid", "Lid", k.mat("aluminium"), (cylinder(0, 0, h - lid_h, r * 0.95, lid_h),)),
        ],
        symmetry="rotational",
    )


@register("Butter", length=(0.060, 0.090), width=(0.030, 0.040), height=(0.020, 0.030))
def butter(k: Kit) -> ObjectModel:
    lx, ly, lz = k["length"], k["width"], k["height"]
    return k.model([Part("body", "Body", k.mat("food"), (box(0, 0, lz / 2, lx, ly, lz),))], symmetry="mirror")


@register("CookieBox", length=(0.050, 0.065), width=(0.120, 0.160), height=(0.150, 0.190))
def cookie_box(k: Kit) -> ObjectModel:
    return lidded_box(k, lid=0.01)


@register("CuttingBoard", length=(0.250, 0.300), width=(0.150, 0.200), thickness=(0.015, 0.020),
          handle_length=(0.050, 0.070))
def cutting_board(k: Kit) -> ObjectModel:
    lx, ly, t, hl = k["length"], k["width"], k["thickness"], k["handle_length"]
    return k.model(
        [
            Part("body", "Body", k.mat("wood"), (box(0, 0, t / 2, lx, ly, t),)),
            Part("handle", "Handle", k.mat("wood"), (box(lx / 2 + hl / 2 - 0.002, 0, t / 2, hl + 0.004, 0.04, t),)),
        ],
        symmetry="mirror",
        regions=(Region("top", (-lx / 2, -ly / 2, t), (lx / 2, ly / 2, t + 0.1)),),
    )
