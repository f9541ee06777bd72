"""Detector app factory and lifespan."""

import asyncio

from fastapi import FastAPI

from services.common.app import build_app
from services.detector.api import router
from services.detector.config import DetectorSettings, get_settings
from services.detector.detection import Detector
from services.detector.registry import REGISTRY


def create_app(settings: DetectorSettings | None = None) -> FastAPI:
    settings = settings or get_settings()

    async def load(app: FastAPI) -> dict:
        factory = REGISTRY.resolve(settings.backend)
        backend = await asyncio.to_thread(factory, settings)
        app.state.backend = backend
        app.state.detector = Detector(backend, settings)
        return {
            "backend": backend.name,
            "model": backend.model_id,
            "trained_scene": backend.trained_scene,
            "camera": backend.camera,
            "violation_confidence": app.state.detector.violation_confidence,
        }

    async def close(app: FastAPI) -> None:
        backend = getattr(app.state, "backend", None)
        if backend is not None:
            await asyncio.to_thread(backend.close)

    return build_app("detector", settings, routers=[router], load=load, close=close)


def app_factory() -> FastAPI:
    """``uvicorn --factory services.detector.main:app_factory``: settings from the environment."""
    return create_app()
