"""The BDDL reader: every file LIBERO ships, known facts of a few, our extensions, and malformed input."""

from __future__ import annotations

import os
from collections import Counter

import pytest

from affordkb.tasks.bddl import And, Atom, BDDLError, Not, Or, evaluate, goal_atoms, libero_files, load_bddl, parse_bddl

LIBERO_SUITES = {"libero_10": 10, "libero_90": 90, "libero_goal": 10, "libero_object": 10, "libero_spatial": 10}


@pytest.fixture(scope="module")
def libero():
    """LIBERO's files by suite/name; a missing wheel fails in CI (make installs it) and skips elsewhere."""
    try:
        files = libero_files()
    except FileNotFoundError as e:
        if os.environ.get("CI"):
            pytest.fail(f"LIBERO's BDDL files are needed in CI: {e}")
        pytest.skip(f"LIBERO's BDDL files are not here: {e}")
    return {f"{f.parent.name}/{f.stem}": f for f in files}


@pytest.fixture(scope="module")
def libero_specs(libero):
    return {k: load_bddl(f) for k, f in libero.items()}


def test_every_libero_file_parses(libero, libero_specs):
    assert len(libero) == 130
    assert Counter(k.split("/")[0] for k in libero) == LIBERO_SUITES
    for key, spec in libero_specs.items():
        assert spec.domain == "robosuite", key
        assert spec.objects and spec.goal_atoms and spec.language, key
        # Every atom names something declared: an object, a fixture or a region.
        names = set(spec.objects) | set(spec.fixtures) | set(spec.regions)
        for atom in list(spec.init) + spec.goal_atoms:
            assert set(atom.args) <= names, (key, atom)
        assert spec.extra == {}, key  # LIBERO's files use no section we do not know


def test_mug_in_microwave_facts(libero_specs):
    s = libero_specs["libero_10/KITCHEN_SCENE6_put_the_yellow_and_white_mug_in_the_microwave_and_close_it"]
    assert s.problem == "libero_kitchen_tabletop_manipulation"
    assert s.language == "put the yellow and white mug in the microwave and close it"
    assert s.goal == And((Atom("in", ("white_yellow_mug_1", "microwave_1_heating_region")),
                          Atom("close", ("microwave_1",))))
    assert s.fixtures == {"kitchen_table": "kitchen_table", "microwave_1": "microwave"}
    assert s.objects == {"porcelain_mug_1": "porcelain_mug", "white_yellow_mug_1": "white_yellow_mug"}
    assert s.obj_of_interest == ("white_yellow_mug_1", "microwave_1")
    assert Atom("open", ("microwave_1",)) in s.init
    r = s.regions["kitchen_table_porcelain_mug_init_region"]
    assert (r.name, r.target) == ("porcelain_mug_init_region", "kitchen_table")
    assert r.ranges == ((-0.125, -0.275, -0.07500000000000001, -0.225),)
    assert r.yaw_rotation == (0.0, 0.0)
    heat = s.regions["microwave_1_heating_region"]
    assert heat.ranges == () and heat.yaw_rotation is None
    assert s.task == "PickAndPlaceTask" and s.variants == {} and s.grasp_parts == {}


def test_spatial_and_goal_facts(libero_specs):
    key = "libero_spatial/pick_up_the_black_bowl_between_the_plate_and_the_ramekin_and_place_it_on_the_plate"
    s = libero_specs[key]
    assert s.goal_atoms == [Atom("on", ("akita_black_bowl_1", "plate_1"))]
    # Two objects declared in one typed group.
    assert s.objects["akita_black_bowl_1"] == s.objects["akita_black_bowl_2"] == "akita_black_bowl"
    assert s.regions["main_table_cabinet_region"].yaw_rotation == (2.6613777765410678, 2.7242096296128633)
    # Region names repeat across targets: top_region of the cabinet vs. plate_region of the table.
    assert {"wooden_cabinet_1_top_region", "wooden_cabinet_1_top_side", "flat_stove_1_cook_region"} <= set(s.regions)
    rack = libero_specs["libero_goal/put_the_wine_bottle_on_the_rack"]
    assert rack.goal_atoms == [Atom("on", ("wine_bottle_1", "wine_rack_1_top_region"))]
    assert rack.obj_of_interest == ("wine_bottle_1", "wine_rack_1_top_region")
    # Goal predicates over the whole set (counted with grep over each file's :goal section).
    preds = Counter(a.predicate for sp in libero_specs.values() for a in sp.goal_atoms)
    assert preds == {"in": 63, "on": 61, "close": 11, "turnon": 8, "open": 7, "turnoff": 1}


MINIMAL = """\
(define (problem Tiny)
  (:domain robosuite)
  (:language Put the Mug (the red one) on the plate)
  (:regions
    (mug_region (:target main_table) (:ranges ((-0.1 -0.1 0.0 0.0) (0.0 0.0 0.1 0.1))) (:rgba (1 0 0 1)))
    (top_region (:target shelf_1))
    (top_region (:target main_table) (:ranges ((0 0 0.1 0.1)))))
  (:fixtures main_table - table shelf_1 - shelf)
  (:objects Mug_1 - porcelain_mug plate_1 - plate loose_1)  ; loose_1 has no type
  (:obj_of_interest mug_1 plate_1)
  (:init (On mug_1 main_table_mug_region) (On plate_1 main_table_top_region))
  (:goal (Or (And (On mug_1 plate_1) (Not (Open shelf_1))) (In mug_1 shelf_1_top_region)))
  (:requirements :strips)
  (:task cuttingtask)
  (:variants (mug_1 slippery) (loose_1 small))
  (:grasp_part (mug_1 HANDLE)))
"""


def test_dialect_details_and_extensions():
    s = parse_bddl(MINIMAL)
    assert s.language == "Put the Mug (the red one) on the plate"  # free text keeps its case and parentheses
    assert s.objects == {"mug_1": "porcelain_mug", "plate_1": "plate", "loose_1": "object"}
    assert set(s.regions) == {"main_table_mug_region", "shelf_1_top_region", "main_table_top_region"}
    assert s.regions["main_table_mug_region"].ranges == ((-0.1, -0.1, 0.0, 0.0), (0.0, 0.0, 0.1, 0.1))
    assert s.regions["main_table_mug_region"].rgba == (1.0, 0.0, 0.0, 1.0)
    on, opened, inside = (Atom("on", ("mug_1", "plate_1")), Atom("open", ("shelf_1",)),
                          Atom("in", ("mug_1", "shelf_1_top_region")))
    assert s.goal == Or((And((on, Not(opened))), inside))
    assert goal_atoms(s.goal) == [on, opened, inside]
    assert evaluate(s.goal, lambda a: a == on) is True
    assert evaluate(s.goal, lambda a: a in (on, opened)) is False
    assert s.extra == {"requirements": (":strips",)}
    assert (s.task, s.variants, s.grasp_parts) == ("CuttingTask", {"mug_1": "slippery", "loose_1": "small"},
                                                   {"mug_1": "Handle"})


def _broken(old: str, new: str) -> str:
    assert old in MINIMAL, old
    return MINIMAL.replace(old, new, 1)


BAD = [
    # (what the file says instead, the line the error must name, words the message must hold)
    (("(:grasp_part (mug_1 HANDLE)))", "(:grasp_part (mug_1 HANDLE))"), 1, "never closed"),
    (("(:grasp_part (mug_1 HANDLE)))", "(:grasp_part (mug_1 HANDLE))))"), 16, "unbalanced"),
    (("(On mug_1 plate_1)", "(On mug_1 bowl_9)"), 12, "bowl_9 is not a declared"),
    (("(On mug_1 main_table_mug_region)", "(On mug_1)"), 11, "on takes 2"),
    (("(-0.1 -0.1 0.0 0.0)", "(-0.1 -0.1 0.0)"), 5, "4 numbers"),
    (("(0.0 0.0 0.1 0.1)))", "(0.0 0.0 x 0.1)))"), 5, "must be a number"),
    (("(0 0 0.1 0.1)", "(0.2 0 0.1 0.1)"), 7, "minimum above its maximum"),
    (("(top_region (:target shelf_1))", "(top_region (:size 3))"), 6, "unknown attribute :size"),
    (("(top_region (:target shelf_1))", "(top_region)"), 6, "has no (:target"),
    (("(:task cuttingtask)", "(:task slicing)"), 14, "unknown task 'slicing'"),
    (("(mug_1 slippery)", "(mug_1 sticky)"), 15, "unknown variant 'sticky'"),
    (("(mug_1 HANDLE)", "(mug_1 spout)"), 16, "unknown part class 'spout'"),
    (("(mug_1 HANDLE)", "(cup_3 handle)"), 16, "cup_3 is not declared"),
    (("(:obj_of_interest mug_1", "(:obj_of_interest cup_1"), 10, "cup_1 is not a declared"),
    (("plate_1 - plate loose_1)", "plate_1 - plate mug_1)"), 9, "mug_1 declared twice"),
    (("plate_1 - plate loose_1)", "plate_1 - )"), 9, "'-' at the end"),
    (("(On mug_1 main_table_mug_region)", "(And (On mug_1 main_table_mug_region))"), 11, "and is not allowed"),
    (("(Not (Open shelf_1))", "(Not (Open shelf_1) (Open shelf_1))"), 12, "not takes one"),
    (("(:requirements :strips)", "(:init)"), 13, "section :init given twice"),
    (("(:domain robosuite)", ""), 1, "missing section :domain"),
    (("(define (problem Tiny)", "(defun (problem Tiny)"), 1, "expected (define"),
]


@pytest.mark.parametrize("change,line,words", BAD, ids=[b[2] for b in BAD])
def test_malformed_input_names_file_line_and_fault(change, line, words):
    with pytest.raises(BDDLError) as e:
        parse_bddl(_broken(*change), source="tiny.bddl")
    assert str(e.value).startswith(f"tiny.bddl:{line}: "), str(e.value)
    assert words in str(e.value)
    assert e.value.line == line


def test_empty_and_trailing_input():
    with pytest.raises(BDDLError, match=r"^x.bddl:1: empty input"):
        parse_bddl("  ; only a comment\n", "x.bddl")
    with pytest.raises(BDDLError, match=r"^x.bddl:18: expected one \(define"):
        parse_bddl(MINIMAL + "\n(extra)\n", "x.bddl")


def test_load_bddl_names_the_path(tmp_path):
    p = tmp_path / "broken.bddl"
    p.write_text(_broken("(On mug_1 plate_1)", "(On mug_1 nowhere)"))
    with pytest.raises(BDDLError, match=rf"^{p}:12: on: nowhere"):
        load_bddl(p)
    p.write_bytes(b"\xff\xfe(define")
    with pytest.raises(BDDLError, match="not UTF-8"):
        load_bddl(p)
