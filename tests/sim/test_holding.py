"""The least holding force: a bisection that leaves the world as the pick left it, and finds what physics says."""

import numpy as np
import pytest

from affordkb.sim.env import make_env
from affordkb.sim.gripper import PhysicsGuard, force_limited_grip
from affordkb.sim.holding import least_holding_force
from affordkb.sim.scene import single_object_scene
from affordkb.sim.skills import Skills, top_down

COMMANDED = 40.0
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def env():
    return make_env(single_object_scene("Box", seed=1), has_offscreen_renderer=False)


def _box_bodies(env) -> np.ndarray:
    return np.unique(env.sim.model.geom_bodyid[env.object_geom_ids["box0"]])


def _pick(env) -> None:
    env.reset()
    env.settle(10)
    pos = env.object_pose("box0")[0]
    height = env.layout.model("box0").facts.dimensions[2]
    assert Skills(env).pick("box0", top_down(pos + [0, 0, height - 0.025], 0.0), lift_height=0.15).ok


def _state(env) -> np.ndarray:
    import mujoco

    m, d = env.sim.model._model, env.sim.data._data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    out = np.empty(mujoco.mj_stateSize(m, spec))
    mujoco.mj_getState(m, d, out, spec)
    return out


def _measure(env, mass_factor: float = 1.0, measure: bool = True, commanded: float = COMMANDED):
    """Pick the box (its mass scaled; the pick squeezes with COMMANDED), measure as if ``commanded`` were the
    trial's force (or not), then hold on for a while: the least force found, and the full physics state and
    warnings after the hold."""
    with PhysicsGuard(env), force_limited_grip(env, COMMANDED):
        env.sim.model.body_mass[_box_bodies(env)] *= mass_factor
        _pick(env)
        h = least_holding_force(env, "box0", commanded, max_slip_mm=10.0, max_slip_deg=5.0) if measure else None
        ranges = env.sim.model.actuator_forcerange.copy()
        assert Skills(env).close("box0").ok  # the trial goes on holding
        return h, _state(env), [w.number for w in env.sim.data.warning], env.timestep, ranges


def test_the_measurement_puts_the_world_back_as_the_pick_left_it(env):
    from affordkb.sim.gripper import finger_actuators

    h, state, warnings, timestep, ranges = _measure(env)
    _, plain_state, plain_warnings, plain_timestep, _ = _measure(env, measure=False)
    # What follows the measurement is what follows no measurement, to the bit: the trial goes on as if unmeasured.
    np.testing.assert_array_equal(state, plain_state)
    assert (warnings, timestep) == (plain_warnings, plain_timestep)
    assert (ranges[finger_actuators(env)] == [-COMMANDED, COMMANDED]).all()  # squeezing as commanded again
    assert h.held_at_commanded and h.least is not None and env.params.holding.low < h.least <= COMMANDED


def test_a_heavier_object_needs_a_firmer_grip(env):
    light, *_ = _measure(env, 1.0)
    heavy, *_ = _measure(env, 4.0)
    low = env.params.holding.low
    assert light.least is not None and heavy.least is not None
    assert light.least > low  # a threshold was found, not the floor
    # Friction holds the weight: four times the mass needs well over twice the squeeze.
    assert heavy.least > 2 * light.least, (light, heavy)
    # A trial that commanded half of that gets its figure from above: the search goes up to the hand's peak force.
    weak, *_ = _measure(env, 4.0, commanded=heavy.least / 2)
    assert not weak.held_at_commanded and weak.least is not None, weak
    assert heavy.least / 2 < weak.least <= env.params.holding.high
