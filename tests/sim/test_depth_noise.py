"""The Kinect-like depth noise: its statistics on synthetic images, its determinism, and its place in Cameras."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from affordkb.params_file import ParamsError
from affordkb.sim.depth_noise import DepthNoise
from affordkb.sim.params import PARAMS_FILE, load_params

SIZE = 200  # synthetic images are SIZE x SIZE: 40 000 pixels


def model(**changes) -> DepthNoise:
    """The packaged model with some settings changed."""
    return DepthNoise(dataclasses.replace(DepthNoise.from_settings().params, **changes))


def plane(z: float) -> np.ndarray:
    return np.full((SIZE, SIZE), z, dtype=np.float32)


def step(near: float = 0.8, far: float = 1.2) -> np.ndarray:
    """The left half at `near`, the right half at `far`: one vertical edge between columns SIZE/2-1 and SIZE/2."""
    d = plane(near)
    d[:, SIZE // 2:] = far
    return d


def test_the_packaged_settings_are_nguyens_kinect_fit():
    p = DepthNoise.from_settings().params
    assert (p.axial_a, p.axial_b, p.axial_c) == (0.0012, 0.0019, 0.4)
    assert DepthNoise.from_settings().sigma(1.4) == pytest.approx(0.0031)


@pytest.mark.parametrize("z", [0.5, 1.5])
def test_the_axial_sigma_matches_the_model(z):
    # A fronto-parallel plane: the lateral shift moves samples of equal depth and there are no edges, so what
    # changes a pixel is the axial noise alone. Over ~40 000 pixels the sample standard deviation's relative
    # standard error is 1 / sqrt(2 N) = 0.35 %; 2 % is more than five of them, and far below what a wrong
    # model would give (sigma(0.5) is 1.22 mm, sigma(1.5) 3.50 mm).
    noise = model(quantisation_inverse_step=None)
    out = noise.apply(plane(z), np.random.default_rng(0))
    err = out[out > 0].astype(np.float64) - z
    assert err.std() == pytest.approx(noise.sigma(z), rel=0.02)
    assert abs(err.mean()) < 4 * noise.sigma(z) / math.sqrt(err.size)  # unbiased


def test_the_noise_grows_with_distance():
    noise = model(quantisation_inverse_step=None)
    rng = np.random.default_rng(1)
    sigmas = []
    for z in (0.5, 1.0, 1.5, 2.5):
        out = noise.apply(plane(z), rng)
        sigmas.append(float((out[out > 0] - z).std()))
    assert sigmas == sorted(sigmas) and sigmas[-1] > 5 * sigmas[0]


def test_pixels_at_a_step_edge_drop_at_the_set_probability():
    # Without the lateral shift the edge is exactly the two columns either side of the step.
    noise = model(lateral_sigma_px=0.0)
    p = noise.params
    out = noise.apply(step(), np.random.default_rng(2))
    missing = out == 0
    edge = missing[:, SIZE // 2 - 1:SIZE // 2 + 1]
    flat = np.concatenate([missing[:, :SIZE // 2 - 1], missing[:, SIZE // 2 + 1:]], axis=1)
    # 400 edge pixels: a binomial share's standard error is at most 0.025, so 0.08 is over three of them.
    expected_edge = 1 - (1 - p.edge_drop_probability) * (1 - p.dropout_probability)
    assert edge.mean() == pytest.approx(expected_edge, abs=0.08)
    # 39 600 flat pixels lose only the random dropout share (standard error 0.00035 at 0.005).
    assert flat.mean() == pytest.approx(p.dropout_probability, abs=0.002)


def test_with_the_lateral_shift_the_losses_stay_near_the_edge():
    p = DepthNoise.from_settings().params
    out = DepthNoise(p).apply(step(), np.random.default_rng(3))
    cols = (out == 0).mean(axis=0)
    near = np.s_[SIZE // 2 - 3:SIZE // 2 + 3]
    assert cols[near].sum() > p.edge_drop_probability  # two columns' worth at the set probability, spread over six
    assert np.delete(cols, near).mean() == pytest.approx(p.dropout_probability, abs=0.002)  # as in the flat part


def test_the_lateral_shift_moves_samples_by_its_sigma():
    # No axial noise and no losses: every output pixel is some input pixel's sample. Each direction's rounded
    # Gaussian shift is nonzero with P(|N(0, s)| > 0.5); a pixel keeps its own sample when both are zero.
    s = 0.6
    noise = model(axial_a=0.0, axial_b=0.0, edge_drop_probability=0.0, dropout_probability=0.0,
                  quantisation_inverse_step=None, lateral_sigma_px=s)
    depth = (0.5 + 1e-5 * np.arange(SIZE * SIZE)).reshape(SIZE, SIZE).astype(np.float32)  # every value distinct
    out = noise.apply(depth, np.random.default_rng(4))
    assert np.isin(out, depth).all()
    inner = np.s_[5:-5, 5:-5]  # away from the border, where a shift past it is clipped
    p_axis = math.erfc(0.5 / (s * math.sqrt(2)))
    moved = float((out[inner] != depth[inner]).mean())
    assert moved == pytest.approx(1 - (1 - p_axis) ** 2, abs=0.01)  # 36 100 pixels: standard error 0.0026
    src = np.searchsorted(depth.ravel(), out.ravel())
    dv = src // SIZE - np.arange(SIZE * SIZE) // SIZE
    assert np.abs(dv).max() <= 6 * s  # no sample comes from far away


def test_same_seed_same_image_and_different_seeds_differ():
    noise, depth = DepthNoise.from_settings(), step()
    a = noise.apply(depth, np.random.default_rng(7))
    assert np.array_equal(a, noise.apply(depth, np.random.default_rng(7)))
    assert not np.array_equal(a, noise.apply(depth, np.random.default_rng(8)))
    assert a.dtype == np.float32 and a.shape == depth.shape
    assert np.array_equal(depth, step())  # the input is not changed


@pytest.mark.parametrize("quantisation", [None, 2.85e-3])
def test_no_nan_and_no_negative_values_and_holes_stay_holes(quantisation):
    # Random depths with holes (0, inf, NaN), depths so small the noise takes them below 0, and absurdly far ones.
    rng = np.random.default_rng(5)
    depth = rng.uniform(0.0, 5.0, (SIZE, SIZE))
    depth[:10] = 1e-4
    depth[-10:] = 1e30
    holes = rng.random(depth.shape) < 0.1
    depth[holes] = rng.choice([0.0, np.inf, np.nan], holes.sum())
    noise = model(quantisation_inverse_step=quantisation)
    for seed in range(5):
        out = noise.apply(depth, np.random.default_rng(seed))
        assert np.isfinite(out).all() and (out >= 0).all()
        assert (out[holes] == 0).all()
        assert out.max() < 6.0  # 1e30 m with noise of ~1e57 m: nothing the sensor can have seen
        assert (out[:10] == 0).mean() > 0.3  # 0.1 mm with 1.5 mm of noise: below 0 half the time


def test_zero_pixels_stay_zero():
    depth = step()
    depth[50:80, 90:120] = 0.0  # a hole across the edge
    depth[::7, ::5] = 0.0
    out = DepthNoise.from_settings().apply(depth, np.random.default_rng(6))
    assert (out[depth == 0] == 0).all()


def test_quantisation_puts_depths_on_inverse_depth_steps():
    q = 2.85e-3
    noise = model(axial_a=0.0, axial_b=0.0, lateral_sigma_px=0.0, edge_drop_probability=0.0,
                  dropout_probability=0.0, quantisation_inverse_step=q)
    depth = np.linspace(0.5, 5.0, SIZE * SIZE).reshape(SIZE, SIZE)
    out = noise.apply(depth, np.random.default_rng(0)).astype(np.float64)
    assert (out > 0).all()
    k = 1.0 / (q * out)
    assert np.allclose(k, np.rint(k), atol=1e-3)
    # Within half a step of the true depth, the step growing as q z^2; 1 % for float32 and the step's change
    # across one step.
    assert (np.abs(out - depth) <= 0.5 * q * depth**2 * 1.01).all()
    assert len(np.unique(out)) < len(np.unique(depth)) / 10


def test_a_missing_depth_noise_key_is_an_error_naming_it(tmp_path):
    raw = json.loads(PARAMS_FILE.read_text())
    path = tmp_path / "params.json"
    del raw["depth_noise"]["axial_b"]
    path.write_text(json.dumps(raw))
    with pytest.raises(ParamsError, match="missing key 'depth_noise.axial_b'"):
        load_params(path)
    with pytest.raises(ParamsError, match="missing key 'depth_noise.axial_b'"):
        DepthNoise.from_settings(path)
    del raw["depth_noise"]
    path.write_text(json.dumps(raw))
    with pytest.raises(ParamsError, match="missing key 'depth_noise'"):
        load_params(path)


# ------------------------------------------------------------------ a rendered frame

@pytest.fixture(scope="module")
def mug_env():
    from affordkb.sim.env import make_env
    from affordkb.sim.scene import single_object_scene

    env = make_env(single_object_scene("Mug", seed=4, xy=(0.05, 0.02), yaw=2.0))
    env.settle(10)
    return env


def old_depth(env, camera: str, w: int, h: int) -> np.ndarray:
    """The depth image as Cameras made it before it had a noise model (camera.py, as it was)."""
    from robosuite.utils.camera_utils import get_real_depth_map

    _, raw = env.sim.render(width=w, height=h, camera_name=camera, depth=True)
    dep = np.flipud(get_real_depth_map(env.sim, raw)).astype(np.float32)
    return dep[..., 0] if dep.ndim == 3 else dep


def test_a_rendered_frame_with_and_without_depth_noise(mug_env):
    from affordkb.sim.camera import Cameras

    plain = Cameras(mug_env, depth_noise=None, seed=3).render("agentview")
    Cameras(mug_env)._context()  # old_depth renders into the current context, with the same render flags
    assert np.array_equal(plain.depth, old_depth(mug_env, "agentview", 256, 256))
    assert np.array_equal(plain.depth, Cameras(mug_env).render("agentview").depth)

    noise = DepthNoise.from_settings()
    noisy = Cameras(mug_env, depth_noise=noise, seed=0).render("agentview")
    again = Cameras(mug_env, depth_noise=noise, seed=0).render("agentview")
    assert np.array_equal(noisy.depth, again.depth)
    assert noisy.depth.dtype == np.float32 and not np.array_equal(noisy.depth, plain.depth)
    # The labels are the true surface's; the images other than depth are as rendered.
    assert np.array_equal(noisy.object_ids, plain.object_ids) and np.array_equal(noisy.part_ids, plain.part_ids)
    assert np.array_equal(noisy.rgb, plain.rgb)

    seen = noisy.depth > 0
    assert 0.99 > seen.mean() > 0.95  # edges and dropout lose a few per cent
    true = plain.depth[seen].astype(np.float64)
    diff = np.abs(noisy.depth[seen] - true)
    # Pure axial noise has a median |error| of 0.67 sigma; the lateral shift adds the slope of the table seen at
    # a slant, and edges that move. Within one sigma at each pixel's depth, and at the median depth:
    assert 0 < np.median(diff / noise.sigma(true)) < 1.0
    assert 0 < np.median(diff) < noise.sigma(np.median(true))
