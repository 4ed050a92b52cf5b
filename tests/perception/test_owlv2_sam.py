"""The OWLv2 + SAM detector's plumbing, on tiny randomly initialised models saved to a tmp dir (no hub, no mocks).

A random model detects nothing real, so these tests check what does not depend on trained weights: boxes,
labels and scores come from OWLv2's outputs, masks from SAM at the frame's size, the threshold is applied,
and a missing backend falls back to the sim detector with a message naming what is missing.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import numpy as np
import pytest
from tiny_models import tiny_configs, write_tiny_clip_tokenizer

from affordkb.perception.detectors import owlv2_sam
from affordkb.perception.detectors.base import DETECTORS, BackendUnavailable, Detection, make_detector
from affordkb.perception.detectors.owlv2_sam import Owlv2SamDetector, _nms, _pixel_boxes
from affordkb.perception.detectors.sim import SimDetector
from affordkb.perception.frame import FrameError, RGBDFrame

os.environ["HF_HUB_OFFLINE"] = "1"  # nothing here may reach a hub; set before transformers is imported

PROMPTS = ["mug", "kitchen knife", "bowl"]


@pytest.fixture(scope="module")
def model_dirs(tmp_path_factory) -> tuple[Path, Path]:
    """Directories holding a tiny OWLv2 (32 px input, 4x4 patches) and a tiny SAM (64 px input)."""
    pytest.importorskip("transformers")
    import torch
    from transformers import (
        CLIPTokenizer,
        Owlv2Config,
        Owlv2ForObjectDetection,
        Owlv2ImageProcessorPil,
        Owlv2Processor,
        SamConfig,
        SamImageProcessorPil,
        SamModel,
        SamProcessor,
    )

    root = tmp_path_factory.mktemp("models")
    write_tiny_clip_tokenizer(root / "tok")
    # 16 tokens a query, as the real OWLv2 tokenizer
    tok = CLIPTokenizer.from_pretrained(root / "tok", model_max_length=16, local_files_only=True)
    torch.manual_seed(0)
    text_cfg, vision_cfg = tiny_configs(tok)

    owl_cfg = Owlv2Config(
        text_config=text_cfg,
        vision_config=vision_cfg,
        projection_dim=32)
    owl = Owlv2ForObjectDetection(owl_cfg).eval()
    with torch.no_grad():
        # Random heads of unit-variance weights saturate: every box collapses to a corner and every score to 0
        # or 1. Shrinking their last layers keeps the model random but makes it predict roughly its prior
        # boxes (one per patch) with scores spread around 0.6, so box scaling and the threshold are exercised.
        owl.box_head.dense2.weight.mul_(0.002)
        owl.class_head.logit_scale.weight.mul_(0.05)
        owl.class_head.logit_shift.weight.mul_(0.05)
    owl.save_pretrained(root / "owlv2")
    Owlv2Processor(image_processor=Owlv2ImageProcessorPil(size={"height": 32, "width": 32}),
                   tokenizer=tok).save_pretrained(root / "owlv2")

    sam_cfg = SamConfig(
        vision_config=dict(hidden_size=32, output_channels=32, num_hidden_layers=1, num_attention_heads=2,
                           image_size=64, patch_size=8, window_size=4, global_attn_indexes=[0], num_pos_feats=16,
                           mlp_dim=64),
        prompt_encoder_config=dict(hidden_size=32, image_size=64, patch_size=8, mask_input_channels=4),
        mask_decoder_config=dict(hidden_size=32, mlp_dim=64, num_attention_heads=2, iou_head_hidden_dim=32))
    SamModel(sam_cfg).eval().save_pretrained(root / "sam")
    SamProcessor(image_processor=SamImageProcessorPil(
        size={"longest_edge": 64}, pad_size={"height": 64, "width": 64},
        mask_size={"longest_edge": 16}, mask_pad_size={"height": 16, "width": 16})).save_pretrained(root / "sam")
    return root / "owlv2", root / "sam"


def make_frame(h: int = 64, w: int = 64, seed: int = 0) -> RGBDFrame:
    rgb = np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)
    k = np.array([[50.0, 0, w / 2], [0, 50.0, h / 2], [0, 0, 1]])
    return RGBDFrame(depth=np.ones((h, w)), intrinsics=k, extrinsics=np.eye(4), rgb=rgb)


def raw_owl_scores(owl_dir: Path, frame: RGBDFrame, prompts: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Per patch: OWLv2's best sigmoid score and the index of its prompt, straight from the model."""
    import torch
    from transformers import Owlv2ForObjectDetection, Owlv2Processor

    proc = Owlv2Processor.from_pretrained(owl_dir, local_files_only=True)
    model = Owlv2ForObjectDetection.from_pretrained(owl_dir, local_files_only=True).eval()
    with torch.inference_mode():
        logits = model(**proc(text=[prompts], images=frame.rgb, return_tensors="pt")).logits[0]
    best = logits.max(dim=-1)
    return torch.sigmoid(best.values).numpy(), best.indices.numpy()


@pytest.fixture(scope="module")
def detector(model_dirs) -> Owlv2SamDetector:
    owl_dir, sam_dir = model_dirs
    return Owlv2SamDetector(owlv2_path=owl_dir, sam_path=sam_dir, score_threshold=0.0)


def check_detections(dets: list[Detection], frame: RGBDFrame, prompts: list[str]) -> None:
    h, w = frame.shape
    for d in dets:
        assert isinstance(d, Detection)
        assert d.label in prompts
        assert 0.0 <= d.score <= 1.0
        assert d.mask.shape == (h, w) and d.mask.dtype == bool and d.mask.any()
        x0, y0, x1, y1 = d.box
        assert all(isinstance(v, int) for v in d.box)
        assert 0 <= x0 < x1 <= w and 0 <= y0 < y1 <= h
        assert d.name is None and d.parts == {}
    assert [d.score for d in dets] == sorted((d.score for d in dets), reverse=True)


def test_registered():
    assert DETECTORS["owlv2"] is Owlv2SamDetector


def test_detect_plumbing(detector, model_dirs):
    frame = make_frame()
    dets = detector.detect(frame, PROMPTS)
    assert len(dets) >= 2  # threshold 0 keeps every patch's box that survives NMS and has mask pixels
    check_detections(dets, frame, PROMPTS)
    # scores and labels are OWLv2's: each detection is some patch's best score, labelled with that patch's prompt
    scores, labels = raw_owl_scores(model_dirs[0], frame, PROMPTS)
    for d in dets:
        match = np.flatnonzero(np.isclose(scores, d.score, rtol=0, atol=1e-6))
        assert len(match) >= 1, f"score {d.score} is not one of OWLv2's {scores}"
        assert d.label in {PROMPTS[labels[i]] for i in match}
    # each box prompts SAM separately: different boxes must not all get the same mask
    assert len({d.mask.tobytes() for d in dets}) > 1


def test_threshold_respected(model_dirs):
    frame = make_frame()
    scores, _ = raw_owl_scores(model_dirs[0], frame, PROMPTS)
    t = float(np.median(scores))
    owl_dir, sam_dir = model_dirs
    all_dets = Owlv2SamDetector(owl_dir, sam_dir, score_threshold=0.0).detect(frame, PROMPTS)
    some = Owlv2SamDetector(owl_dir, sam_dir, score_threshold=t).detect(frame, PROMPTS)
    assert 0 < len(some) < len(all_dets)
    assert all(d.score > t for d in some)
    assert {(d.label, d.box) for d in some} <= {(d.label, d.box) for d in all_dets}
    assert Owlv2SamDetector(owl_dir, sam_dir, score_threshold=1.0).detect(frame, PROMPTS) == []


def test_default_threshold_is_the_module_constant(model_dirs):
    assert Owlv2SamDetector(*model_dirs).score_threshold == owlv2_sam.SCORE_THRESHOLD


def test_non_square_frame(detector):
    # OWLv2 sees the image padded to a square: boxes must still land inside the 48x80 frame, masks at its size
    frame = make_frame(48, 80, seed=1)
    dets = detector.detect(frame, ["mug"])
    assert dets
    check_detections(dets, frame, ["mug"])


def test_prompts_required(detector):
    frame = make_frame()
    for bad in (None, [], "mug"):
        with pytest.raises(ValueError, match="prompts"):
            detector.detect(frame, bad)
    with pytest.raises(ValueError, match="non-empty"):
        detector.detect(frame, ["mug", "  "])


def test_needs_rgb(detector):
    frame = make_frame()
    no_rgb = RGBDFrame(depth=frame.depth, intrinsics=frame.intrinsics, extrinsics=frame.extrinsics)
    with pytest.raises(FrameError, match="rgb"):
        detector.detect(no_rgb, PROMPTS)


def test_pixel_boxes_clipped_rounded_out_and_filtered():
    raw = np.array([[-5.2, 3.5, 70.1, 10.2],  # runs past the left and right edges
                    [63.9, 47.5, 63.95, 47.6],  # a sliver of the bottom-right pixel
                    [10, 10, 10, 10],  # no area
                    [20, 50, 30, 60]])  # wholly on the padding below a 48-pixel-high image
    boxes, inside = _pixel_boxes(raw, h=48, w=64)
    assert inside.tolist() == [True, True, False, False]
    assert boxes[inside].tolist() == [[0, 3, 64, 11], [63, 47, 64, 48]]


def test_nms_per_label():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [0, 0, 10, 10], [20, 20, 30, 30]])
    scores = np.array([0.5, 0.9, 0.4, 0.3])
    labels = np.array([0, 0, 1, 0])
    # box 0 overlaps the better box 1 of the same prompt; box 2 is the same place but another prompt
    assert _nms(boxes, scores, labels, 0.5).tolist() == [1, 2, 3]


# ------------------------------------------------------------------ backend missing
@pytest.fixture
def no_paths(monkeypatch):
    monkeypatch.delenv(owlv2_sam.OWLV2_ENV, raising=False)
    monkeypatch.delenv(owlv2_sam.SAM_ENV, raising=False)


def test_unavailable_without_paths(no_paths):
    with pytest.raises(BackendUnavailable, match="AFFORDKB_OWLV2"):
        Owlv2SamDetector()


def test_make_detector_falls_back_to_sim(no_paths, caplog):
    with caplog.at_level(logging.WARNING, logger="affordkb.perception.detectors.base"):
        det = make_detector("owlv2")
    assert isinstance(det, SimDetector)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any("owlv2" in m and "AFFORDKB_OWLV2" in m and "sim" in m for m in warnings), warnings


def test_make_detector_without_fallback_raises(no_paths):
    with pytest.raises(BackendUnavailable):
        make_detector("owlv2", fallback=None)


def test_missing_sam_is_named(no_paths, model_dirs):
    with pytest.raises(BackendUnavailable, match="AFFORDKB_SAM"):
        Owlv2SamDetector(owlv2_path=model_dirs[0])


def test_directory_without_weights_is_named(no_paths, tmp_path, model_dirs):
    (tmp_path / "config.json").write_text("{}")
    with pytest.raises(BackendUnavailable, match=f"{tmp_path}.*no weights"):
        Owlv2SamDetector(owlv2_path=tmp_path, sam_path=model_dirs[1])
    with pytest.raises(BackendUnavailable, match="does not exist"):
        Owlv2SamDetector(owlv2_path=tmp_path / "nowhere", sam_path=model_dirs[1])


def test_paths_from_env(monkeypatch, model_dirs):
    monkeypatch.setenv(owlv2_sam.OWLV2_ENV, str(model_dirs[0]))
    monkeypatch.setenv(owlv2_sam.SAM_ENV, str(model_dirs[1]))
    det = make_detector("owlv2", score_threshold=0.0)
    assert isinstance(det, Owlv2SamDetector)
    check_detections(det.detect(make_frame(), PROMPTS), make_frame(), PROMPTS)


def test_scene_graph_builder_uses_owlv2_with_the_ontologys_labels(detector, kb):
    """The pipeline end to end with the open-vocabulary backend: prompts from the ontology, masks from SAM."""
    from affordkb.perception.scene_graph import SceneGraphBuilder

    builder = SceneGraphBuilder(kb, detector=detector, encoder="lexical", visual="text")
    frame = make_frame()
    dets = detector.detect(frame, builder.prompts)
    graph = builder.build(frame)
    assert "mug" in builder.prompts and "wine bottle" in builder.prompts
    # Each detection is an object, but one whose mask another's took over (overlapping masks are made exclusive)
    assert 0 < len(graph.objects) <= len(dets)
    assert {o.label for o in graph.objects} <= set(builder.prompts)
    assert len({o.name for o in graph.objects}) == len(graph.objects)  # mug0, mug1 ... never twice
