"""Model weights on disk: where they are and whether they are complete. Nothing here fetches from a hub."""

from __future__ import annotations

import os
from pathlib import Path

WEIGHT_FILES = ("model.safetensors", "model.safetensors.index.json",  # what save_pretrained writes, either format
                "pytorch_model.bin", "pytorch_model.bin.index.json")


def local_model_dir(path: str | os.PathLike | None, env: str, what: str, error: type[Exception]) -> Path:
    """The directory of a saved model: `path`, else the env variable; `error` says what is missing."""
    chosen = path if path is not None else os.environ.get(env)
    if not chosen:
        raise error(f"no {what} weights: set {env} to a local model directory (or pass its path)")
    d = Path(chosen).expanduser()
    source = "given path" if path is not None else env
    if not d.is_dir():
        raise error(f"{what} weights directory {d} ({source}) does not exist")
    if not (d / "config.json").is_file():
        raise error(f"{what} weights directory {d} ({source}) has no config.json")
    if not any((d / f).is_file() for f in WEIGHT_FILES):
        raise error(f"{what} weights directory {d} ({source}) has no weights ({' or '.join(WEIGHT_FILES)})")
    return d


def load_pretrained(model_cls_name: str, processor_cls_name: str, model_dir: Path, device: str, what: str,
                    error: type[Exception]):
    """A transformers model and its processor from a local directory only, or `error` saying why not."""
    try:
        import torch  # noqa: F401  (the models need it; fail here with a clear message)
        import transformers
    except ImportError as e:
        raise error(f"{what} needs torch and transformers (pip install '.[perception]'): {e}") from e
    os.environ.setdefault("HF_HUB_OFFLINE", "1")  # belt and braces: the weights are on disk; never ask a hub
    try:
        proc = getattr(transformers, processor_cls_name).from_pretrained(model_dir, local_files_only=True)
        model = getattr(transformers, model_cls_name).from_pretrained(model_dir, local_files_only=True)
    except (OSError, ValueError) as e:
        raise error(f"cannot load {what} from {model_dir}: {e}") from e
    return model.to(device).eval(), proc
