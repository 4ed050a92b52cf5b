"""The monitor's and the executive's settings: execution/params.json, typed and read strictly."""

from __future__ import annotations

import json

import pytest

from affordkb.execution.params import PARAMS_FILE, load_execution_params, monitor_params
from affordkb.params_file import ParamsError


def test_the_packaged_monitor_settings_load():
    p = monitor_params()
    assert (p.lookahead_s, p.still_m, p.safe_height, p.retreat_speed, p.retreat_pos_tolerance) == \
        (0.5, 0.002, 0.25, 0.5, 0.02)
    assert (p.sweep_tolerance_m, p.vertical_approach, p.clearance_above, p.max_height) == (0.001, 0.9, 0.12, 0.5)


@pytest.mark.parametrize("edit, says", [
    (lambda m: m.update(look_ahead_s=0.5), "unknown key 'monitor.look_ahead_s'"),
    (lambda m: m.pop("safe_height"), "missing key 'monitor.safe_height'"),
    (lambda m: m.update(max_height="high"), "'monitor.max_height' must be a number"),
])
def test_a_bad_key_names_itself_and_the_file(tmp_path, edit, says):
    raw = json.loads(PARAMS_FILE.read_text())
    edit(raw["monitor"])
    path = tmp_path / "params.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(ParamsError, match=f"^{path}: ") as e:
        load_execution_params(path)
    assert says in str(e.value)
