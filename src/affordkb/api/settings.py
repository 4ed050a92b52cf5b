"""The service's settings: limits from limits.json (data, not literals in code), and where it serves."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from pathlib import Path

LIMITS_FILE = Path(__file__).with_name("limits.json")


@dataclass(frozen=True)
class Limits:
    """What one request may ask for; see limits.json for the values in force."""

    max_body_bytes: int
    max_frame_body_bytes: int  # POST /scenes/{id}/frames: an npz of a frame (1280 x 1024 pixels is some 10 MB)
    max_frame_pixels: int  # height x width of a frame's depth (and of its rgb and segmentation)
    max_frame_names: int  # entries in a frame's instance_names and in its part_names
    max_frame_name_chars: int  # characters of one such entry, and of the camera's name
    max_goal_chars: int
    max_name_chars: int
    max_instruction_chars: int
    query_timeout_ms_default: int
    query_timeout_ms_max: int
    query_backstop_ms: int
    query_answers_default: int
    query_answers_max: int
    query_inference_limit: int
    query_text_limit_chars: int
    query_stack_limit_bytes: int
    plan_top: int
    engine_queue_max: int  # sandboxed queries that may wait for the engine; past it, 503 with Retry-After
    engine_busy_retry_after_s: int

    @classmethod
    def load(cls, path: Path = LIMITS_FILE, **overrides: int) -> Limits:
        data = {k: v for k, v in json.loads(path.read_text()).items() if not k.startswith("_")}
        data.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**data)


@dataclass(frozen=True)
class Settings:
    """Everything create_app() needs.

    Attributes:
        store: keep scenes on disk in this folder (Oxigraph); None keeps them in memory.
        store_url: keep scenes in this SPARQL server (`oxigraph serve`), shared with every process that names it
            (`affordkb serve --workers N`); instead of `store`. Only ever the operator's, never a client's.
        token: when set, every write and query needs `Authorization: Bearer <token>`.
        allowed_hosts: the Host headers served (exact, lower case, with the port where a client sends one);
            any other gets 400, which stops a browser page that rebinds its DNS name to this machine.
            None serves every Host (an app made in-process, e.g. under a test client).
        query_threads: reader threads (each with its own SWI-Prolog engine) that prove the clients' sandboxed goals
            side by side; 0 leaves them to the one engine thread, between the writes (PrologEngine.start_readers).
    """

    store: str | None = None
    token: str | None = None
    allowed_hosts: frozenset[str] | None = None
    limits: Limits = dataclasses.field(default_factory=Limits.load)
    store_url: str | None = None
    query_threads: int = 2

    def to_json(self) -> str:
        """The settings as JSON, for the worker processes of `affordkb serve --workers N` (from_json reads it)."""
        data = dataclasses.asdict(self)
        data["allowed_hosts"] = None if self.allowed_hosts is None else sorted(self.allowed_hosts)
        return json.dumps(data)

    @classmethod
    def from_json(cls, text: str) -> Settings:
        """Settings from to_json()'s text; a key it does not know is an error, naming the key."""
        data = json.loads(text)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown settings {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        hosts = data.get("allowed_hosts")
        data["allowed_hosts"] = None if hosts is None else frozenset(hosts)
        data["limits"] = Limits(**data["limits"]) if "limits" in data else Limits.load()
        return cls(**data)
