"""Planner app factory and lifespan."""

import asyncio

from fastapi import FastAPI

from services.common.app import build_app
from services.planner.api import router
from services.planner.config import PlannerSettings, get_settings
from services.planner.registry import REGISTRY

DESCRIPTION = (
    "The DoReMi planner (paper 4.1, 4.2): the next skill and the constraints to monitor while it runs. "
    "A request's `admissible_skills` and `admissible_constraints` are those of the sim session the episode "
    "runs in (`GET /v1/sessions/{id}` of the sim service: `admissible_skills`, `admissible_constraints`). "
    "Errors are problem JSON (RFC 9457)."
)


def create_app(settings: PlannerSettings | None = None) -> FastAPI:
    settings = settings or get_settings()

    async def load(app: FastAPI) -> dict:
        factory = REGISTRY.resolve(settings.backend)
        app.state.backend = await asyncio.to_thread(factory, settings)
        backend = app.state.backend
        return {"backend": backend.name, "model": backend.model_id, "plan_timeout_s": backend.plan_timeout_s}

    async def close(app: FastAPI) -> None:
        backend = getattr(app.state, "backend", None)
        if backend is not None:
            await backend.close()

    async def check(app: FastAPI) -> dict:
        return await app.state.backend.check_health()

    return build_app(
        "planner", settings, routers=[router], load=load, close=close, check=check, description=DESCRIPTION
    )


def app_factory() -> FastAPI:
    """``python -m services.common.serve services.planner.main:app_factory``: settings from the environment."""
    return create_app()
