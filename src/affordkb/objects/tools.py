"""Tools lying flat on the table: knife, hammer, spatula, screwdriver (handle along -x, working end +x)."""

from __future__ import annotations

import numpy as np

from affordkb.objects.model import ObjectModel, Part, Primitive
from affordkb.objects.registry import Kit, register
from affordkb.objects.shapes import ALONG_X, box, hex_bar


@register("Knife", handle_length=(0.095, 0.115), handle_width=(0.018, 0.022), handle_height=(0.016, 0.020),
          blade_length=(0.110, 0.140), blade_width=(0.022, 0.028))
def knife(k: Kit) -> ObjectModel:
    hl, hw, hh = k["handle_length"], k["handle_width"], k["handle_height"]
    bl, bw = k["blade_length"], k["blade_width"]
    bt = 0.002
    return k.model(
        [
            Part("handle", "Handle", k.mat("wood"), (box(-hl / 2, 0, hh / 2, hl, hw, hh),)),
            # Blade lies flat with its underside on the table, like a knife put down.
            Part("blade", "Blade", k.mat("steel"), (box(bl / 2, 0, bt / 2, bl, bw, bt),)),
        ],
        symmetry="mirror",
    )


@register("Hammer", handle_length=(0.200, 0.250), handle_width=(0.022, 0.028), head_length=(0.080, 0.100),
          head_size=(0.024, 0.030))
def hammer(k: Kit) -> ObjectModel:
    hl, hw, ll, hs = k["handle_length"], k["handle_width"], k["head_length"], k["head_size"]
    hz = hw * 0.8
    return k.model(
        [
            Part("handle", "Handle", k.mat("wood"), (box(-hl / 2, 0, hz / 2, hl, hw, hz),)),
            Part("head", "Head", k.mat("steel"), (box(hs / 2, 0, hs / 2, hs, ll, hs),)),
        ],
        symmetry="mirror",
    )


@register("Spatula", handle_length=(0.140, 0.180), handle_width=(0.018, 0.022), tip_length=(0.070, 0.090),
          tip_width=(0.050, 0.065))
def spatula(k: Kit) -> ObjectModel:
    hl, hw, tl, tw = k["handle_length"], k["handle_width"], k["tip_length"], k["tip_width"]
    hz = 0.014
    return k.model(
        [
            Part("handle", "Handle", k.mat("plastic"), (box(-hl / 2, 0, hz / 2, hl, hw, hz),)),
            Part("tip", "Tip", k.mat("steel"), (box(tl / 2, 0, 0.0015, tl, tw, 0.003),)),
        ],
        symmetry="mirror",
    )


@register("Screwdriver", handle_length=(0.085, 0.105), handle_radius=(0.012, 0.015), shaft_length=(0.070, 0.100),
          shaft_radius=(0.0025, 0.0035))
def screwdriver(k: Kit) -> ObjectModel:
    hl, hr, sl, sr = k["handle_length"], k["handle_radius"], k["shaft_length"], k["shaft_radius"]
    # A hexagonal handle (a round one would roll) with the shaft on its axis, clear of the table.
    apothem = hr * np.cos(np.pi / 6)
    handle = hex_bar(hr, hl, (-hl / 2, 0.0, apothem))
    shaft = Primitive("cylinder", (sr, sl / 2), (sl / 2, 0.0, apothem), ALONG_X)
    return k.model(
        [
            Part("handle", "Handle", k.mat("rubber"), tuple(handle)),
            Part("tip", "Tip", k.mat("steel"), (shaft,)),
        ],
        symmetry="rotational",
    )
