"""Tiny model files for tests that must not fetch anything: written here, offline."""

from __future__ import annotations

import json
from pathlib import Path


def write_tiny_clip_tokenizer(d: Path) -> None:
    """A CLIP BPE vocabulary: the 256 byte symbols, each also as a word end, two merges, and the specials.

    The end-of-text token gets the highest id because CLIP pools the text at argmax(input_ids).
    """
    from transformers.convert_slow_tokenizer import bytes_to_unicode

    d.mkdir(parents=True, exist_ok=True)
    chars = list(bytes_to_unicode().values())
    vocab = {c: i for i, c in enumerate(chars)}
    vocab.update({c + "</w>": len(chars) + i for i, c in enumerate(chars)})
    merges = [("m", "u"), ("mu", "g</w>")]
    for a, b in merges:
        vocab[a + b] = len(vocab)
    vocab["<|startoftext|>"] = len(vocab)
    vocab["<|endoftext|>"] = len(vocab)
    (d / "vocab.json").write_text(json.dumps(vocab))
    (d / "merges.txt").write_text("#version: 0.2\n" + "".join(f"{a} {b}\n" for a, b in merges))


def tiny_configs(tok) -> tuple[dict, dict]:
    """Text and vision tower sizes of the tiny CLIP-family models (CLIP, OWLv2): one layer, 32 wide."""
    text = dict(vocab_size=len(tok), hidden_size=32, intermediate_size=64, num_hidden_layers=1,
                num_attention_heads=2, max_position_embeddings=16, bos_token_id=tok.bos_token_id,
                eos_token_id=tok.eos_token_id, pad_token_id=tok.pad_token_id)
    vision = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=1, num_attention_heads=2,
                  image_size=32, patch_size=8)
    return text, vision
