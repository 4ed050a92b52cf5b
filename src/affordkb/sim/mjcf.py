"""Turns an :class:`ObjectModel` into a robosuite ``MujocoObject`` (MJCF body tree)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.objects import MujocoObject
from robosuite.utils.mjcf_utils import array_to_string

from affordkb.objects.facts import object_facts
from affordkb.objects.model import ObjectModel
from affordkb.sim.params import SimParams, default_params

FREE_JOINT = "joint0"


def collision_geom_name(part: str, i: int) -> str:
    return f"{part}_g{i}"


def visual_geom_name(part: str, i: int) -> str:
    return f"{part}_v{i}"


def joint_name(body: str) -> str:
    return f"{body}_joint"


DEFORMABLE = "deformable"
CORE_BODY = "core"


def flex_name(part: str) -> str:
    return f"{part}_flex"


def flexcomp_element(model: ObjectModel, soft: dict, contact, facts_mass: float) -> tuple[ET.Element, float]:
    """A ``flexcomp`` box filling the model's one box (``params.variants.deformable``) and the core's mass.

    The flexcomp is a surface grid plus a centre vertex, meshed into tetrahedra that share the centre. It is
    placed in a body at the box centre; with ``dof="radial"`` each vertex slides along the ray from
    that centre, so the body keeps a rigid frame (the free joint) while the box squashes and bulges.
    """
    part = model.parts[0]
    prim = part.primitives[0]
    mat = part.material
    r = float(soft["radius"])
    count = [int(n) for n in soft["count"]]
    spacing = [(2 * h - 2 * r) / (n - 1) for h, n in zip(prim.size, count)]
    core_mass = facts_mass * float(soft["core_mass_fraction"])
    # A box flexcomp has its surface grid plus a centre vertex (the apex of every tetrahedron). With radial
    # dofs the centre is the core body itself and its share of the mass is dropped: add it back.
    nx, ny, nz = count
    nvert = nx * ny * nz - max(nx - 2, 0) * max(ny - 2, 0) * max(nz - 2, 0) + 1
    flex_mass = (facts_mass - core_mass) * nvert / (nvert - 1)
    el = ET.Element("flexcomp", attrib={
        "name": flex_name(part.name), "type": "box", "dim": "3", "dof": "radial",
        "count": array_to_string(count), "spacing": array_to_string(spacing), "pos": "0 0 0",
        "radius": str(r), "mass": str(flex_mass), "rgba": array_to_string(mat.rgba),
    })
    ET.SubElement(el, "contact", attrib={
        "condim": str(contact.condim), "priority": str(contact.priority), "selfcollide": "none",
        "friction": array_to_string([mat.friction, contact.torsional_friction, contact.rolling_friction]),
        "solref": array_to_string(contact.solref), "solimp": array_to_string(contact.solimp),
    })
    ET.SubElement(el, "edge", attrib={"damping": str(soft["edge_damping"])})
    ET.SubElement(el, "elasticity", attrib={"young": str(soft["young"]), "poisson": str(soft["poisson"])})
    return el, core_mass


class PartObject(MujocoObject):
    """A robosuite object whose geoms are grouped by part.

    Each primitive becomes a collision geom (group 0, the part's density and friction, the contact
    settings of ``params.contact``) and a massless visual twin (group 1) that cameras see. Names are
    prefixed by robosuite with ``<model.name>_``: ``mug0_handle_g0``, ``mug0_main``, ``mug0_joint0``.
    """

    def __init__(self, model: ObjectModel, params: SimParams | None = None):
        super().__init__(obj_type="all", duplicate_collision_geoms=False)
        self.model = model
        self.params = params or default_params()
        self._name = model.name
        self._facts = object_facts(model)
        self._obj = self._get_object_subtree()
        self._get_object_properties()

    # -- MujocoObject interface -------------------------------------------------------------------
    def exclude_from_prefixing(self, inp) -> bool:
        return False

    def _get_object_subtree(self) -> ET.Element:
        c = self.params.contact
        soft = self.params.variants.get(self.model.variant, {})
        solref = soft.get("solref", c.solref)
        solimp = soft.get("solimp", c.solimp)
        root = ET.Element("body", attrib={"name": "main"})
        if self.model.movable:
            root.append(ET.Element("joint", attrib={"name": FREE_JOINT, "type": "free", "damping": "0.0005"}))
        if self.deformable:
            return self._deformable_subtree(root, soft)
        bodies = {"main": root}
        for b in self.model.bodies:  # parents come before children in a model's body list
            el = ET.SubElement(
                bodies[b.parent], "body", attrib={"name": b.name, "pos": array_to_string(b.pos),
                                                  "quat": array_to_string(b.quat)}
            )
            if b.joint is not None:
                j = b.joint
                ET.SubElement(
                    el,
                    "joint",
                    attrib={
                        "name": joint_name(b.name),
                        "type": j.kind,
                        "axis": array_to_string(j.axis),
                        "pos": array_to_string(j.pos),
                        "range": array_to_string(j.range),
                        "limited": "true",
                        "damping": str(j.damping),
                        "frictionloss": str(j.frictionloss),
                        "armature": "0.01",
                    },
                )
            bodies[b.name] = el
        for part in self.model.parts:
            mat = part.material
            friction = array_to_string([mat.friction, c.torsional_friction, c.rolling_friction])
            rgba = array_to_string(mat.rgba)
            for i, prim in enumerate(part.primitives):
                common = {"type": prim.kind, "size": array_to_string(prim.size), "pos": array_to_string(prim.pos),
                          "quat": array_to_string(prim.quat)}
                bodies[part.body].append(
                    ET.Element(
                        "geom",
                        attrib={
                            **common,
                            "name": collision_geom_name(part.name, i),
                            "group": "0",
                            "density": str(mat.density),
                            "friction": friction,
                            "condim": str(c.condim),
                            "priority": str(c.priority),
                            "solref": array_to_string(solref),
                            "solimp": array_to_string(solimp),
                            "margin": str(c.margin),
                            "rgba": rgba,
                        },
                    )
                )
                bodies[part.body].append(
                    ET.Element(
                        "geom",
                        attrib={
                            **common,
                            "name": visual_geom_name(part.name, i),
                            "group": "1",
                            "contype": "0",
                            "conaffinity": "0",
                            "density": "0",
                            "rgba": rgba,
                        },
                    )
                )
        root.append(ET.Element("site", attrib={"name": "default_site", "pos": "0 0 0", "size": "0.002",
                                                "rgba": "1 0 0 0", "group": "0"}))
        return root

    @property
    def deformable(self) -> bool:
        return self.model.variant == DEFORMABLE

    def _deformable_subtree(self, root: ET.Element, soft: dict) -> ET.Element:
        """Main body (free joint, the core's inertia) with a child at the box centre holding the flexcomp."""
        prim = self.model.parts[0].primitives[0]
        flex, core_mass = flexcomp_element(self.model, soft, self.params.contact, self._facts.mass)
        h = prim.size
        inertia = [core_mass * (h[1] ** 2 + h[2] ** 2) / 3, core_mass * (h[0] ** 2 + h[2] ** 2) / 3,
                   core_mass * (h[0] ** 2 + h[1] ** 2) / 3]
        root.append(ET.Element("inertial", attrib={"pos": array_to_string(prim.pos), "mass": str(core_mass),
                                                   "diaginertia": array_to_string(inertia)}))
        core = ET.SubElement(root, "body", attrib={"name": CORE_BODY, "pos": array_to_string(prim.pos)})
        core.append(flex)
        root.append(ET.Element("site", attrib={"name": "default_site", "pos": "0 0 0", "size": "0.002",
                                                "rgba": "1 0 0 0", "group": "0"}))
        return root

    def flex(self) -> str | None:
        """Compiled name of the flex of a deformable object (None for rigid ones)."""
        return self.naming_prefix + flex_name(self.model.parts[0].name) if self.deformable else None

    # -- placement helpers robosuite expects --------------------------------------------------------
    @property
    def bottom_offset(self) -> np.ndarray:
        return np.array([0.0, 0.0, self._facts.bbox_lo[2]])

    @property
    def top_offset(self) -> np.ndarray:
        return np.array([0.0, 0.0, self._facts.bbox_hi[2]])

    @property
    def horizontal_radius(self) -> float:
        lo, hi = np.array(self._facts.bbox_lo[:2]), np.array(self._facts.bbox_hi[:2])
        return float(np.max(np.linalg.norm([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]], axis=1)))

    def get_bounding_box_half_size(self) -> np.ndarray:
        return np.array(self._facts.dimensions) / 2

    # -- names of our parts in the compiled model ----------------------------------------------------
    def part_geoms(self, part: str, visual: bool = False) -> list[str]:
        p = self.model.part(part)
        if self.deformable:  # a flex, not geoms
            return []
        name = visual_geom_name if visual else collision_geom_name
        return [self.naming_prefix + name(part, i) for i in range(len(p.primitives))]

    def body_name(self, body: str = "main") -> str:
        return self.naming_prefix + body

    def joint_of(self, body: str) -> str:
        return self.naming_prefix + joint_name(body)

    @property
    def free_joint(self) -> str | None:
        return self.naming_prefix + FREE_JOINT if self.model.movable else None
