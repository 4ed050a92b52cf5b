"""How a trial is judged and disturbed: tasks/params.json, typed and read strictly."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from affordkb.execution.disturbances import ArmError, NoiseSettings, PoseNoise, Push, PushSettings
from affordkb.params_file import ParamsError
from affordkb.tasks.params import PARAMS_FILE, load_trial_params, trial_params


def test_the_packaged_trial_settings_load():
    p = trial_params()
    assert (p.stable_slip_mm, p.stable_slip_deg, p.attempts) == (10.0, 5.0, 3)
    assert p.cameras == ("agentview", "birdview", "frontview")
    assert (p.drawer_open_fraction, p.door_open_angle) == (0.95, 0.85)
    assert p.disturb["noise"] == NoiseSettings(0.01, 3.0) and p.disturb["push"] == PushSettings(0.06, (15, 45))
    assert p.disturb["arm"].offset_m == 0.008


@pytest.mark.parametrize("edit, says", [
    (lambda d: d.update(attempt=3), "unknown key 'attempt'"),
    (lambda d: d.pop("cameras"), "missing key 'cameras'"),
    (lambda d: d.update(attempts=3.0), "'attempts' must be an integer"),
    (lambda d: d["disturb"].update(wind={"speed_m_s": 3}), "unknown key 'disturb.wind'"),
    (lambda d: d["disturb"].pop("push"), "missing key 'disturb.push'"),
    (lambda d: d["disturb"]["noise"].pop("sigma_deg"), "missing key 'disturb.noise.sigma_deg'"),
])
def test_a_bad_key_names_itself_and_the_file(tmp_path, edit, says):
    raw = json.loads(PARAMS_FILE.read_text())
    edit(raw)
    path = tmp_path / "params.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(ParamsError, match=f"^{path}: ") as e:
        load_trial_params(path)
    assert says in str(e.value)


class _Objects:
    def __init__(self, where: dict):
        self.where = where
        self.objects = {n: SimpleNamespace(model=SimpleNamespace(movable=True)) for n in where}

    def object_pose(self, name):
        return np.asarray(self.where[name], float), np.array([1.0, 0, 0, 0])


def test_a_trials_disturbances_come_in_the_order_named_from_its_seed():
    from affordkb.tasks.executor import make_disturbances

    env = _Objects({"mug0": (0.0, 0.0, 0.8), "box0": (0.0, 0.1, 0.8)})
    made = make_disturbances(["push", "noise", "arm", "push"], env, "mug0", seed=11)
    assert [type(d) for d in made] == [Push, PoseNoise, ArmError, Push]
    rng = np.random.default_rng(11)  # one stream per trial: the pushes draw their steps from it in turn
    first, second = int(rng.integers(15, 45)), int(rng.integers(15, 45))
    assert (made[0].at_step, made[3].at_step) == (first, second)
    assert made[0].neighbour == "box0" and made[0].offset == pytest.approx((0.0, -0.06, 0.0))
    assert (made[1].sigma_m, made[1].sigma_deg, made[1].seed) == (0.01, 3.0, 11)
    assert np.array_equal(made[2].offset, ArmError(0.008, seed=11).offset)
    assert make_disturbances(["push"], _Objects({"mug0": (0, 0, 0.8)}), "mug0", seed=1) == []  # nothing to push
