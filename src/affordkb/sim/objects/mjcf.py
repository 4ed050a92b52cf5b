"""Turns an :class:`ObjectModel` into a robosuite ``MujocoObject`` (MJCF body tree)."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
from robosuite.models.objects import MujocoObject
from robosuite.utils.mjcf_utils import array_to_string

from affordkb.sim.objects.geometry import object_facts
from affordkb.sim.objects.model import ObjectModel
from affordkb.sim.params import SimParams, default_params

FREE_JOINT = "joint0"


def collision_geom_name(part: str, i: int) -> str:
    return f"{part}_g{i}"


def visual_geom_name(part: str, i: int) -> str:
    return f"{part}_v{i}"


def joint_name(body: str) -> str:
    return f"{body}_joint"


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
        name = visual_geom_name if visual else collision_geom_name
        return [self.naming_prefix + name(part, i) for i in range(len(p.primitives))]

    def body_name(self, body: str = "main") -> str:
        return self.naming_prefix + body

    def joint_of(self, body: str) -> str:
        return self.naming_prefix + joint_name(body)

    @property
    def free_joint(self) -> str | None:
        return self.naming_prefix + FREE_JOINT if self.model.movable else None
