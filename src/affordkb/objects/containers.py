"""Containers and flat things: box, book, basket, caddy with compartments, wine rack."""

from __future__ import annotations

from affordkb.objects.model import ObjectModel, Part, Region
from affordkb.objects.registry import Kit, register
from affordkb.objects.shapes import box, open_box


@register("Box", length=(0.045, 0.060), width=(0.045, 0.060), height=(0.045, 0.080))
def box_object(k: Kit) -> ObjectModel:
    return lidded_box(k, lid=0.006)


def lidded_box(k: Kit, lid: float) -> ObjectModel:
    """A cardboard box of k's length, width and height whose top `lid` metres are its lid (Box, CookieBox)."""
    lx, ly, lz = k["length"], k["width"], k["height"]
    return k.model(
        [
            Part("body", "Body", k.mat("cardboard"), (box(0, 0, (lz - lid) / 2, lx, ly, lz - lid),)),
            Part("lid", "Lid", k.mat("cardboard"), (box(0, 0, lz - lid / 2, lx, ly, lid),)),
        ],
        symmetry="mirror",
    )


@register("Book", length=(0.150, 0.220), width=(0.110, 0.160), height=(0.020, 0.040))
def book(k: Kit) -> ObjectModel:
    lx, ly, lz = k["length"], k["width"], k["height"]
    return k.model([Part("body", "Body", k.mat("paper"), (box(0, 0, lz / 2, lx, ly, lz),))], symmetry="mirror")


@register("Basket", length=(0.180, 0.240), width=(0.120, 0.160), height=(0.060, 0.080),
          handle_height=(0.060, 0.090))
def basket(k: Kit) -> ObjectModel:
    lx, ly, h, hh = k["length"], k["width"], k["height"], k["handle_height"]
    wall, floor, bar = 0.008, 0.008, 0.012
    base, walls = open_box(lx, ly, h, wall, floor)
    # An arch over the basket: two posts standing on the long walls and a bar across, along y.
    handle = (
        box(0, ly / 2 - wall / 2, h + hh / 2, bar, wall, hh),
        box(0, -ly / 2 + wall / 2, h + hh / 2, bar, wall, hh),
        box(0, 0, h + hh - bar / 2, bar, ly, bar),
    )
    inner = (lx / 2 - wall, ly / 2 - wall)
    return k.model(
        [
            Part("body", "Body", k.mat("wicker"), (base, *walls)),
            Part("handle", "Handle", k.mat("wicker"), handle),
        ],
        symmetry="mirror",
        regions=(Region("inside", (-inner[0], -inner[1], floor), (inner[0], inner[1], h)),),
    )


@register("Caddy", length=(0.220, 0.260), width=(0.130, 0.160), height=(0.070, 0.090),
          handle_height=(0.050, 0.070))
def caddy(k: Kit) -> ObjectModel:
    lx, ly, h, hh = k["length"], k["width"], k["height"], k["handle_height"]
    wall, floor = 0.008, 0.008
    base, walls = open_box(lx, ly, h, wall, floor)
    # The middle divider rises above the walls to a handle; it splits the caddy into two compartments.
    divider = box(0, 0, floor + (h + hh - floor) / 2, 0.012, ly - 2 * wall, h + hh - floor)
    grip = box(0, 0, h + hh - 0.008, 0.02, ly * 0.6, 0.016)
    half = (lx / 2 - wall - 0.006) / 2
    comp0 = box(-(0.006 + half), 0, floor + 0.001, 2 * half, ly - 2 * wall, 0.002)
    comp1 = box(+(0.006 + half), 0, floor + 0.001, 2 * half, ly - 2 * wall, 0.002)
    iy = ly / 2 - wall
    return k.model(
        [
            Part("body", "Body", k.mat("plastic"), (base, *walls)),
            Part("handle", "Handle", k.mat("plastic"), (divider, grip)),
            Part("compartment0", "Compartment", k.mat("plastic"), (comp0,)),
            Part("compartment1", "Compartment", k.mat("plastic"), (comp1,)),
        ],
        symmetry="mirror",
        regions=(
            Region("compartment0", (-lx / 2 + wall, -iy, floor), (-0.006, iy, h)),
            Region("compartment1", (0.006, -iy, floor), (lx / 2 - wall, iy, h)),
        ),
    )


@register("WineRack", length=(0.180, 0.220), width=(0.240, 0.280), slots=(3, 3), unscaled=("slots",))
def wine_rack(k: Kit) -> ObjectModel:
    lx, ly, n = k["length"], k["width"], int(round(k["slots"]))
    base_t, rail_h, rail_w = 0.015, 0.04, 0.012
    pitch = ly / n
    body = [box(0, 0, base_t / 2, lx, ly, base_t)]
    # Rails along x between the slots cradle bottles lying along x.
    for i in range(n + 1):
        y = -ly / 2 + i * pitch
        y = min(max(y, -ly / 2 + rail_w / 2), ly / 2 - rail_w / 2)
        body.append(box(0, y, base_t + rail_h / 2, lx, rail_w, rail_h))
    regions = tuple(
        Region(f"slot{i}", (-lx / 2, -ly / 2 + i * pitch + rail_w / 2, base_t),
               (lx / 2, -ly / 2 + (i + 1) * pitch - rail_w / 2, base_t + 0.1))
        for i in range(n)
    )
    return k.model([Part("body", "Body", k.mat("wood"), tuple(body))], symmetry="mirror", regions=regions)
