"""GET /health: the server answers, Prolog answers, and what it holds."""

from __future__ import annotations

from fastapi import APIRouter

from affordkb.api.deps import ServiceDep

router = APIRouter(tags=["health"])


@router.get("/health", summary="Liveness: the server and its Prolog engine answer")
def health(service: ServiceDep) -> dict:
    prolog = bool(service.engine.query("true", limit=1, time_limit=1.0))
    try:
        from affordkb.sim.builtin import SCENES

        builtin = sorted(SCENES)
    except ImportError:  # the sim extra is not installed: no plannable scenes
        builtin = []
    return {"status": "ok", "prolog": prolog, "scenes": len(service.store.scenes()),
            "persistent": service.settings.store is not None or service.shared, "shared": service.shared,
            "builtin_scenes": [] if service.shared else builtin}
