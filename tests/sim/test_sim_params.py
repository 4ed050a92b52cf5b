"""Parameter files are read strictly: every key a field, every field a key, values of their field's kind."""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, fields

import pytest

from affordkb.params_file import ParamsError, load
from affordkb.sim.params import PARAMS_FILE, SkillParams, load_params


@dataclass(frozen=True)
class Inner:
    gain: float
    steps: int


@dataclass(frozen=True)
class Outer:
    inner: Inner
    span: tuple[float, float]
    names: tuple[str, ...]
    by_name: dict[str, tuple[float, float]]


GOOD = {"_why": "comments start with _", "inner": {"gain": 2, "steps": 3, "_why": "here too"}, "span": [0.1, 0.2],
        "names": ["a", "b"], "by_name": {"x": [1.0, 2.0], "_why": "and in maps"}}


def write(tmp_path, data) -> str:
    path = tmp_path / "params.json"
    path.write_text(json.dumps(data))
    return str(path)


def test_a_good_file_is_typed_and_keeps_its_numbers(tmp_path):
    p = load(Outer, write(tmp_path, GOOD))
    assert p == Outer(Inner(2, 3), (0.1, 0.2), ("a", "b"), {"x": (1.0, 2.0)})
    assert type(p.inner.gain) is int  # not converted: the file's value is the value computed with


@pytest.mark.parametrize("edit, says", [
    (lambda d: d["inner"].update(gian=1.0), "unknown key 'inner.gian'"),
    (lambda d: d.update(extra=1), "unknown key 'extra'"),
    (lambda d: d["inner"].pop("steps"), "missing key 'inner.steps'"),
    (lambda d: d.pop("span"), "missing key 'span'"),
    (lambda d: d["inner"].update(steps=3.0), "'inner.steps' must be an integer"),
    (lambda d: d["inner"].update(gain="fast"), "'inner.gain' must be a number"),
    (lambda d: d["inner"].update(gain=True), "'inner.gain' must be a number"),
    (lambda d: d.update(span=[0.1]), "'span' must hold 2 values, not 1"),
    (lambda d: d.update(span=0.1), "'span' must be a list"),
    (lambda d: d.update(names=["a", 1]), "'names[1]' must be a str"),
    (lambda d: d.update(inner=[1, 2]), "inner must be an object of Inner's keys"),
    (lambda d: d["by_name"].update(y=[1.0, "b"]), "'by_name.y[1]' must be a number"),
])
def test_a_bad_key_or_value_is_an_error_naming_it_and_the_file(tmp_path, edit, says):
    data = json.loads(json.dumps(GOOD))
    edit(data)
    path = write(tmp_path, data)
    with pytest.raises(ParamsError, match="^" + re.escape(path)) as e:
        load(Outer, path)
    assert says in str(e.value)


def test_a_file_that_is_not_json_names_its_line(tmp_path):
    path = tmp_path / "params.json"
    path.write_text('{\n  "inner": ,\n}')
    with pytest.raises(ParamsError, match=re.escape(f"{path}:2: not JSON")):
        load(Outer, path)


def test_the_packaged_simulation_parameters_load(tmp_path):
    p = load_params()
    assert p.control.freq == 20 and p.skills.carry_pos_tolerance == 0.02
    assert p.region("center") == ((-0.1, 0.1), (-0.12, 0.12))
    raw = json.loads(PARAMS_FILE.read_text())
    raw["skills"]["carry_pos_tol"] = raw["skills"].pop("carry_pos_tolerance")
    with pytest.raises(ParamsError, match="unknown key 'skills.carry_pos_tol'"):
        load_params(write(tmp_path, raw))
    del raw["skills"]
    with pytest.raises(ParamsError, match="missing key 'skills'"):
        load_params(write(tmp_path, raw))


# The values sim/skills.py had as literals before they became data: each must be the same number.
SKILLS_AS_THEY_WERE = {
    "approach_speed": 0.4, "approach_hold_factor": 2, "reconfigure_tolerance_factor": 2, "carry_speed": 0.6,
    "carry_pos_tolerance": 0.02, "carry_hold_steps": 10, "place_above": 0.05, "place_lower_speed": 0.4,
    "set_down_speed": 0.3, "set_down_pos_tolerance": 0.015, "set_down_hold_steps": 10,
    "insert_speeds": (0.6, 0.4, 0.3), "retreat_pos_tolerance": 0.02, "free_spot_grid": 7, "down_approach_z": -0.7,
    "joint7_margin": 0.15, "plan_arm_tilt_deg": 45, "handle_grip_depth": 0.03, "handle_pregrasp_standoff": 0.08,
    "drag_speed": 0.2, "hinge_settle_tolerance": 0.03, "slide_settle_tolerance": 0.005,
    "hinge_reached_tolerance": 0.15, "slide_reached_tolerance": 0.02, "fixture_retreat_height": 0.08,
    "door_open_angle": 0.85, "drawer_open_distance": 0.15, "door_push_at": 0.55, "door_pad_below_top": 0.045,
    "finger_clear": 0.012, "door_standoff": 0.04, "door_above": 0.06, "door_above_pos_tolerance": 0.015,
    "door_reach_pos_tolerance": 0.01, "door_push_past": 0.01, "door_closed_fraction": 0.5, "door_back_out": 0.06,
    "door_rise": 0.06,
}
# Added since, with the perceived runs' feel of "held" (not literals before), and the approach's own tolerance
# (control.pos_tolerance before it, which it equals in our scenes).
NEW_SKILLS = {"held_min_width": 0.003, "held_min_force": 1.0, "approach_pos_tolerance": 0.006}


def test_the_skills_parameters_are_the_numbers_the_code_had():
    skills = load_params().skills
    assert {f.name for f in fields(SkillParams)} == set(SKILLS_AS_THEY_WERE) | set(NEW_SKILLS)
    assert {f.name: getattr(skills, f.name) for f in fields(SkillParams)} == SKILLS_AS_THEY_WERE | NEW_SKILLS
