"""The simulator's detector with segmentation noise: boundaries off by at most the set pixels, parts within their
object, misses at the set rate, one seed one output; and without noise, the exact masks it always gave."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.ndimage import binary_dilation, binary_erosion

from affordkb.params_file import ParamsError
from affordkb.perception.detectors import make_detector
from affordkb.perception.detectors.sim import NOISE_FILE, SegmentationNoise, SimDetector
from affordkb.perception.frame import RGBDFrame

H, W = 120, 200
GRID = (3, 4)  # objects in rows x columns
SIDE = 24  # an object is a SIDE x SIDE square (576 pixels)


def synthetic_frame() -> RGBDFrame:
    """GRID objects `thing0`.. on a plain background, each a square with a `body` part and a `handle` strip down
    its right side; one more object, `speck0`, too small to detect; `thing0`'s handle is a sliver."""
    inst = np.zeros((H, W), dtype=np.int32)
    parts = np.zeros((H, W), dtype=np.int32)
    inames, pnames = {}, {}
    for k in range(GRID[0] * GRID[1]):
        r, c = divmod(k, GRID[1])
        v, u = 8 + r * (SIDE + 12), 8 + c * (SIDE + 24)
        oid, name = k + 1, f"thing{k}"
        inst[v:v + SIDE, u:u + SIDE] = oid
        inames[oid] = name
        handle = 2 if k == 0 else 6  # thing0's handle: 2 x SIDE pixels, under 10 once eroded or cut
        parts[v:v + SIDE, u:u + SIDE - handle] = 2 * k + 1
        parts[v:v + SIDE, u + SIDE - handle:u + SIDE] = 2 * k + 2
        pnames[2 * k + 1], pnames[2 * k + 2] = (name, "body"), (name, "handle")
    speck = len(inames) + 1
    inst[H - 6:H - 2, W - 6:W - 2] = speck  # 16 pixels, fewer than min_pixels
    inames[speck] = "speck0"
    return RGBDFrame(depth=np.ones((H, W)), intrinsics=np.array([[100.0, 0, W / 2], [0, 100.0, H / 2], [0, 0, 1]]),
                     extrinsics=np.eye(4), instance_ids=inst, part_ids=parts, instance_names=inames,
                     part_names=pnames)


FRAME = synthetic_frame()
N_OBJECTS = GRID[0] * GRID[1]


def truth(name: str) -> np.ndarray:
    oid = next(i for i, n in FRAME.instance_names.items() if n == name)
    return FRAME.instance_ids == oid


def part_truth(name: str, part: str) -> np.ndarray:
    pid = next(i for i, n in FRAME.part_names.items() if n == (name, part))
    return FRAME.part_ids == pid


def grown(mask: np.ndarray, k: int) -> np.ndarray:
    return binary_dilation(mask, iterations=k) if k else mask


def shrunk(mask: np.ndarray, k: int) -> np.ndarray:
    return binary_erosion(mask, iterations=k) if k else mask


def within(a: np.ndarray, b: np.ndarray) -> bool:
    return not (a & ~b).any()


def test_without_noise_the_detections_are_the_segmentation():
    for det in (SimDetector(), SimDetector(noise=None, seed=3)):
        dets = det.detect(FRAME)
        assert [d.name for d in dets] == [f"thing{k}" for k in range(N_OBJECTS)]  # no speck: 16 < 20 pixels
        for d in dets:
            assert d.label == "thing" and d.score == 1.0
            assert np.array_equal(d.mask, truth(d.name))
            assert sorted(d.parts) == ["body", "handle"]
            for part, pm in d.parts.items():
                assert np.array_equal(pm, part_truth(d.name, part))


def test_noisy_masks_are_off_by_at_most_the_set_pixels_and_parts_stay_in_their_object():
    noise = SegmentationNoise.from_settings()
    ke, kd = noise.erode_px_max, noise.dilate_px_max
    eroded = dilated = 0
    for seed in range(40):
        for d in SimDetector(noise=noise, seed=seed).detect(FRAME):
            true = truth(d.name)
            assert within(shrunk(true, ke), d.mask) and within(d.mask, grown(true, kd))
            eroded += within(d.mask, true) and d.mask.sum() < true.sum()
            dilated += within(true, d.mask) and d.mask.sum() > true.sum()
            assert noise.score_range[0] <= d.score <= noise.score_range[1] < 1.0
            for part, pm in d.parts.items():
                pt = part_truth(d.name, part)
                assert within(pm, d.mask)
                assert within(pm, grown(pt, kd)) and within(shrunk(pt, ke) & d.mask, pm)
                assert pm.sum() >= noise.drop_parts_below_px
    # Both ways occur, each about 2 times in 5 (k uniform on -2..2): 480 detections at most.
    assert eroded > 100 and dilated > 100


def test_a_sliver_of_a_part_is_dropped():
    noise = SegmentationNoise.from_settings()
    kept = []
    for seed in range(40):
        dets = {d.name: d for d in SimDetector(noise=noise, seed=seed).detect(FRAME)}
        if "thing0" in dets:
            kept.append("handle" in dets["thing0"].parts)
            assert "body" in dets["thing0"].parts
    # thing0's 2-pixel-wide handle is lost when it is eroded (or its object by 2 pixels), kept otherwise.
    assert 0 < sum(kept) < len(kept)


@pytest.mark.parametrize("miss", [None, 0.3])
def test_misses_happen_at_the_set_probability(miss):
    noise = SegmentationNoise.from_settings()
    if miss is not None:
        noise = dataclasses.replace(noise, miss_probability=miss)
    seeds = 300
    found = sum(len(SimDetector(noise=noise, seed=s).detect(FRAME)) for s in range(seeds))
    rate = 1 - found / (seeds * N_OBJECTS)
    # 3600 chances: the binomial standard error is at most 0.0077 (at 0.3), so 0.025 is over three of them.
    assert rate == pytest.approx(noise.miss_probability, abs=0.025)


def test_same_seed_same_detections():
    noise = SegmentationNoise.from_settings()

    def run(seed):
        det = SimDetector(noise=noise, seed=seed)
        return [det.detect(FRAME) for _ in range(2)]  # two frames: the Generator goes on

    def same(a, b):
        return len(a) == len(b) and all(
            x.name == y.name and x.score == y.score and np.array_equal(x.mask, y.mask) and x.box == y.box
            and x.parts.keys() == y.parts.keys() and all(np.array_equal(x.parts[p], y.parts[p]) for p in x.parts)
            for x, y in zip(a, b))

    first, second = run(11)
    again = run(11)
    assert same(first, again[0]) and same(second, again[1])
    assert not same(first, second)
    assert not same(first, run(12)[0])


def test_the_settings_are_read_strictly(tmp_path):
    noise = SegmentationNoise.from_settings()
    assert 0 < noise.miss_probability < 1 and noise.score_range[1] < 1
    raw = json.loads(NOISE_FILE.read_text())
    del raw["miss_probability"]
    path = tmp_path / "sim_noise.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(ParamsError, match="missing key 'miss_probability'"):
        SegmentationNoise.from_settings(path)
    with pytest.raises(ValueError, match="score_range"):
        dataclasses.replace(noise, score_range=(0.9, 0.5))


def test_the_registry_passes_noise_and_seed():
    det = make_detector("sim", noise=SegmentationNoise.from_settings(), seed=0)
    assert isinstance(det, SimDetector) and det.noise is not None
    assert all(d.score < 1 for d in det.detect(FRAME))
