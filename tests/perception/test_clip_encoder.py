"""The CLIP affordance encoder on a tiny randomly initialised CLIP saved to a tmp dir (no hub, no mocks)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from tiny_models import tiny_configs, write_tiny_clip_tokenizer

from affordkb.perception.clip_encoder import CLIP_ENV, ClipAffordanceEncoder, ClipUnavailable, crop_box
from affordkb.perception.frame import FrameError, RGBDFrame

os.environ["HF_HUB_OFFLINE"] = "1"  # nothing here may reach a hub; set before transformers is imported

TEXTS = ["grasp the handle", "pour from it", "cut with the blade"]


@pytest.fixture(scope="module")
def clip_dir(tmp_path_factory) -> Path:
    """A tiny CLIP (32 px images, 16-token texts, 16-d joint space) with its processor."""
    pytest.importorskip("transformers")
    import torch
    from transformers import CLIPConfig, CLIPImageProcessorPil, CLIPModel, CLIPProcessor, CLIPTokenizer

    root = tmp_path_factory.mktemp("clip")
    write_tiny_clip_tokenizer(root / "tok")
    tok = CLIPTokenizer.from_pretrained(root / "tok", model_max_length=16, local_files_only=True)
    torch.manual_seed(0)
    text_cfg, vision_cfg = tiny_configs(tok)
    cfg = CLIPConfig(
        text_config=text_cfg,
        vision_config=vision_cfg,
        projection_dim=16)
    CLIPModel(cfg).eval().save_pretrained(root / "model")
    ip = CLIPImageProcessorPil(size={"shortest_edge": 32}, crop_size={"height": 32, "width": 32})
    CLIPProcessor(image_processor=ip, tokenizer=tok).save_pretrained(root / "model")
    return root / "model"


@pytest.fixture(scope="module")
def encoder(clip_dir) -> ClipAffordanceEncoder:
    return ClipAffordanceEncoder(clip_dir)


def rgb(h: int = 64, w: int = 64, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).integers(0, 256, (h, w, 3), dtype=np.uint8)


def test_embeddings_are_unit_vectors(encoder):
    v = encoder.phi_v(rgb(20, 13))
    t = encoder.phi_t(TEXTS)
    assert v.shape == (16,) and t.shape == (3, 16)
    assert np.allclose(np.linalg.norm(v), 1.0) and np.allclose(np.linalg.norm(t, axis=1), 1.0)


def test_similarities_match_clip_forward(encoder, clip_dir):
    # CLIPModel.forward computes logit_scale * cos(image, text) by its own path: our cosines must agree
    import torch
    from transformers import CLIPModel, CLIPProcessor

    crop = rgb(30, 22, seed=3)
    sims = encoder.similarities(crop, TEXTS)
    model = CLIPModel.from_pretrained(clip_dir, local_files_only=True).eval()
    proc = CLIPProcessor.from_pretrained(clip_dir, local_files_only=True)
    with torch.inference_mode():
        out = model(**proc(text=TEXTS, images=crop, padding=True, truncation=True, return_tensors="pt"))
        expected = (out.logits_per_image[0] / model.logit_scale.exp()).numpy()
    assert sims.shape == (3,)
    assert np.all(np.abs(sims) <= 1.0 + 1e-9)
    assert np.allclose(sims, expected, atol=1e-5)
    assert np.ptp(sims) > 1e-4  # a pipeline returning one value for every text fails here


def test_text_order_and_cache(encoder):
    a = encoder.phi_t(TEXTS)
    b = encoder.phi_t(TEXTS[::-1])
    assert np.allclose(a, b[::-1])
    assert np.allclose(encoder.phi_t([TEXTS[1], TEXTS[1]]), a[[1, 1]])
    assert encoder.phi_t([]).shape == (0, 16)
    # longer than the tokenizer's 16 tokens: truncated, not an error
    assert encoder.phi_t(["grasp the handle of the mug firmly and lift it off the table"]).shape == (1, 16)


def test_different_crops_differ(encoder):
    assert not np.allclose(encoder.phi_v(rgb(seed=1)), encoder.phi_v(rgb(seed=2)))


def test_crop_box_expands_ten_percent_and_clips():
    img = rgb(64, 64)
    c = crop_box(img, (10, 20, 30, 30))  # 20 wide, 10 high: 2 and 1 pixels more on each side
    assert c.shape == (12, 24, 3)
    assert np.array_equal(c, img[19:31, 8:32])
    assert crop_box(img, (0, 0, 64, 64)).shape == (64, 64, 3)  # clipped at the image edges
    with pytest.raises(ValueError, match="empty"):
        crop_box(img, (5, 5, 5, 9))


def test_object_similarities_use_the_expanded_crop(encoder):
    frame = RGBDFrame(depth=np.ones((64, 64)), intrinsics=np.array([[50.0, 0, 32], [0, 50.0, 32], [0, 0, 1]]),
                      extrinsics=np.eye(4), rgb=rgb())
    box = (10, 20, 30, 30)
    assert np.allclose(encoder.object_similarities(frame, box, TEXTS),
                       encoder.similarities(crop_box(frame.rgb, box), TEXTS))
    with pytest.raises(ValueError, match="no box"):
        encoder.object_similarities(frame, None, TEXTS)
    no_rgb = RGBDFrame(depth=frame.depth, intrinsics=frame.intrinsics, extrinsics=frame.extrinsics)
    with pytest.raises(FrameError, match="rgb"):
        encoder.crop(no_rgb, box)


def test_bad_inputs(encoder):
    with pytest.raises(ValueError, match="crop"):
        encoder.phi_v(np.zeros((0, 5, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="texts"):
        encoder.phi_t("grasp")
    with pytest.raises(ValueError, match="texts"):
        encoder.phi_t(["grasp", ""])


def test_unavailable_without_path(monkeypatch):
    monkeypatch.delenv(CLIP_ENV, raising=False)
    with pytest.raises(ClipUnavailable, match=CLIP_ENV):
        ClipAffordanceEncoder()
    assert issubclass(ClipUnavailable, RuntimeError)


def test_unavailable_without_weights(tmp_path):
    with pytest.raises(ClipUnavailable, match="does not exist"):
        ClipAffordanceEncoder(tmp_path / "nowhere")
    with pytest.raises(ClipUnavailable, match="no config.json"):
        ClipAffordanceEncoder(tmp_path)
    (tmp_path / "config.json").write_text("{}")
    with pytest.raises(ClipUnavailable, match="no weights"):
        ClipAffordanceEncoder(tmp_path)


def test_path_from_env(monkeypatch, clip_dir):
    monkeypatch.setenv(CLIP_ENV, str(clip_dir))
    assert ClipAffordanceEncoder().path == clip_dir


def test_builder_scores_objects_with_clip_when_weights_exist(clip_dir, monkeypatch, kb):
    from affordkb.perception.affordances import VisualAffordanceEncoder
    from affordkb.perception.frame import RGBDFrame
    from affordkb.perception.scene_graph import SceneGraphBuilder

    monkeypatch.setenv("AFFORDKB_CLIP", str(clip_dir))
    builder = SceneGraphBuilder(kb, encoder="lexical")  # visual="auto": CLIP, since its weights are on disk
    assert isinstance(builder.phi, VisualAffordanceEncoder)
    ids = np.zeros((64, 64), dtype=np.int32)
    ids[20:40, 20:44] = 1
    k = np.array([[50.0, 0, 32], [0, 50.0, 32], [0, 0, 1]])
    frame = RGBDFrame(depth=np.ones((64, 64)), intrinsics=k, extrinsics=np.eye(4), rgb=rgb(),
                      instance_ids=ids, instance_names={1: "mug0"})
    graph = builder.build(frame)
    mug = graph.objects[0]
    expected = builder.phi.clip.object_similarities(frame, mug.box, builder.phi.texts)
    got = [a.similarity for a in graph.affordances if a.subject == "mug0"]
    assert np.allclose(got, expected, atol=1e-5)
    monkeypatch.delenv("AFFORDKB_CLIP")
    assert not isinstance(SceneGraphBuilder(kb, encoder="lexical").phi, VisualAffordanceEncoder)
