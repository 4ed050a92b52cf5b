"""The HTTP service: `affordkb serve` runs create_app() under uvicorn."""

from affordkb.api.app import create_app
from affordkb.api.settings import Limits, Settings

__all__ = ["Limits", "Settings", "create_app"]
