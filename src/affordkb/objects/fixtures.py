"""Fixtures fixed to the table with moving parts: a microwave with a hinged door, a cabinet with a drawer.

Both face the robot (their front is at -x). Joint positions are positive when opening; a fixture's
joint thresholds say when it counts as Open or Close (LIBERO judges these by joint position).
"""

from __future__ import annotations

from affordkb.objects.model import Body, Joint, ObjectModel, Part, Region
from affordkb.objects.registry import Kit, register
from affordkb.objects.shapes import box

SHELL = 0.015  # shell wall thickness
HANDLE_BAR = 0.012  # bar thickness across the door / drawer front
HANDLE_GRIP = 0.020  # bar thickness along the fingers' closing axis: the servo gripper squeezes ~1000 N/m x half of it
GAP = 0.002  # between moving and fixed parts: they are one welded model, so MuJoCo would let them touch
HANDLE_STANDOFF = 0.055  # room between handle and door for a finger (the fingers close across the bar)


@register("Microwave", fixture=True, depth=(0.280, 0.320), width=(0.300, 0.340), height=(0.200, 0.230))
def microwave(k: Kit) -> ObjectModel:
    d, w, h = k["depth"], k["width"], k["height"]
    t, dt = SHELL, 0.015
    shell = (
        box(0, 0, t / 2, d, w, t),  # floor
        box(0, 0, h - t / 2, d, w, t),  # top
        box(d / 2 - t / 2, 0, h / 2, t, w, h),  # back
        box(0, -w / 2 + t / 2, h / 2, d, t, h),  # left side (hinge side)
        box(0, w / 2 - t / 2, h / 2, d, t, h),  # right side
    )
    # The door body's origin is on the hinge axis at the front-left corner; the panel extends along +y.
    door_body = Body(
        "door",
        pos=(-d / 2 - dt / 2 - GAP, -w / 2, 0.0),
        joint=Joint("hinge", (0.0, 0.0, 1.0), (0.0, 0.0, 0.0), (0.0, 2.0), open_above=0.7, closed_below=0.05),
    )
    panel = box(0, w / 2, h / 2, dt, w, h)
    # A vertical bar near the free edge, held off the door by two low standoffs. It rises 1 cm above
    # the door so a top-down hand, whose body spans ~20 cm along the closing axis, stays above the
    # microwave while the fingers close across the bar.
    bx = -(dt / 2 + HANDLE_STANDOFF + HANDLE_GRIP / 2)
    by = w - 0.035
    z0, z1 = 0.30 * h, h + 0.01
    handle = (
        box(bx, by, (z0 + z1) / 2, HANDLE_GRIP, HANDLE_BAR, z1 - z0),
        box((bx - dt / 2) / 2, by, 0.36 * h, -bx - dt / 2 + 0.002, HANDLE_BAR, HANDLE_BAR),
        box((bx - dt / 2) / 2, by, 0.55 * h, -bx - dt / 2 + 0.002, HANDLE_BAR, HANDLE_BAR),
    )
    return k.model(
        [
            Part("body", "Body", k.mat("appliance"), shell),
            Part("door", "Door", k.mat("panel"), (panel,), body="door"),
            Part("handle", "Handle", k.mat("rubber"), handle, body="door"),
        ],
        bodies=(door_body,),
        movable=False,
        symmetry="none",
        regions=(Region("inside", (-d / 2 + 0.005, -w / 2 + t, t), (d / 2 - t, w / 2 - t, h - t), closed=True),),
    )


@register("Cabinet", fixture=True, depth=(0.300, 0.340), width=(0.300, 0.360), height=(0.200, 0.240),
          drawer_height=(0.080, 0.100))
def cabinet(k: Kit) -> ObjectModel:
    d, w, h, dh = k["depth"], k["width"], k["height"], k["drawer_height"]
    t = SHELL
    z_d = h - t - dh - 0.004  # drawer bottom, just under the top with a gap
    shell = (
        box(0, 0, t / 2, d, w, t),
        box(0, 0, h - t / 2, d, w, t),
        box(d / 2 - t / 2, 0, h / 2, t, w, h),
        box(0, -w / 2 + t / 2, h / 2, d, t, h),
        box(0, w / 2 - t / 2, h / 2, d, t, h),
        box(0, 0, z_d - 0.004 - t / 2, d, w, t),  # shelf under the drawer
        box(-d / 2 + t / 2, 0, (z_d - 0.004 - t) / 2 + t / 2, t, w, z_d - 0.004 - t),  # lower front panel
    )
    # Drawer body origin: on the shell's front plane at the drawer's bottom; it slides out along -x.
    gap = 0.003
    inner_w = w - 2 * t - 2 * gap
    dd = d - t - 0.01  # drawer depth behind its front
    drawer_body = Body(
        "drawer",
        pos=(-d / 2, 0.0, z_d),
        joint=Joint("slide", (-1.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.8 * dd), open_above=0.10, closed_below=0.01,
                    damping=2.0),
    )
    wall = 0.008
    drawer = (
        box(dd / 2, 0, wall / 2, dd, inner_w, wall),  # floor
        box(dd - wall / 2, 0, dh / 2, wall, inner_w, dh),  # back
        box(dd / 2, inner_w / 2 - wall / 2, dh / 2, dd, wall, dh),
        box(dd / 2, -inner_w / 2 + wall / 2, dh / 2, dd, wall, dh),
    )
    # An overlay front that rises past the shell's top, carrying a bar level with the top: a top-down
    # hand (its body ~4.5 cm above the pads, ~20 cm along the closing axis) then clears the cabinet.
    front_h = h + 0.004 - z_d
    front = box(-0.0075 - GAP, 0, front_h / 2, 0.015, w - 2 * gap, front_h)
    bar_len = 0.12
    hx = -(0.015 + GAP + HANDLE_STANDOFF + HANDLE_GRIP / 2)
    hz = h - 0.004 - z_d
    conn_len = -hx - 0.015 - GAP + 0.002
    handle = (
        box(hx, 0, hz, HANDLE_GRIP, bar_len, HANDLE_BAR),
        box((hx - 0.015 - GAP) / 2, bar_len / 2 - HANDLE_BAR / 2, hz, conn_len, HANDLE_BAR, HANDLE_BAR),
        box((hx - 0.015 - GAP) / 2, -bar_len / 2 + HANDLE_BAR / 2, hz, conn_len, HANDLE_BAR, HANDLE_BAR),
    )
    return k.model(
        [
            Part("body", "Body", k.mat("wood"), shell),
            Part("drawer", "Compartment", k.mat("wood"), (*drawer, front), body="drawer"),
            Part("handle", "Handle", k.mat("rubber"), handle, body="drawer"),
        ],
        bodies=(drawer_body,),
        movable=False,
        symmetry="none",
        regions=(
            Region("drawer", (wall, -inner_w / 2 + wall, wall), (dd - wall, inner_w / 2 - wall, dh), body="drawer",
                   closed=True),
        ),
    )
