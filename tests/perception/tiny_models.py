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
