"""Prolog answers as JSON: each value tagged with its kind, so a client never confuses an IRI with a string.

The serializer lives in the knowledge base's layer (affordkb.kb.answers_json), so that `affordkb query --json`
prints the same shape without importing the HTTP service.
"""

from __future__ import annotations

from affordkb.kb.answers_json import answers_json, json_value

__all__ = ["answers_json", "json_value"]
