"""Detector app factory and lifespan."""

import asyncio

from fastapi import FastAPI

from schemas.detector import DescribeRequest, DetectRequest
from services.common.app import build_app
from services.detector.api import router
from services.detector.batching import BatchMetrics, measure_frames_per_s
from services.detector.config import DetectorSettings, get_settings
from services.detector.detection import Detector
from services.detector.registry import REGISTRY

DESCRIPTION = (
    "The DoReMi detector (paper 4.3): yes/no answers of a vision-language model to the constraints on a camera "
    "frame. Requests are `multipart/form-data`: a `frame` part (JPEG or PNG) and a `request` part holding JSON "
    "(DetectRequest, DescribeRequest). Errors are problem JSON (RFC 9457)."
)


def create_app(settings: DetectorSettings | None = None) -> FastAPI:
    settings = settings or get_settings()

    async def load(app: FastAPI) -> dict:
        factory = REGISTRY.resolve(settings.backend)
        backend = await asyncio.to_thread(factory, settings)
        app.state.backend = backend
        app.state.detector = Detector(backend, settings, BatchMetrics(app.state.metrics))
        probed = {}
        if settings.throughput_probe:
            frames_per_s = await asyncio.to_thread(measure_frames_per_s, backend, settings.max_batch)
            probed = {"frames_per_s": round(frames_per_s, 1), "max_batch": settings.max_batch}
        return {
            **probed,
            "backend": backend.name,
            "model": backend.model_id,
            "trained_scene": backend.trained_scene,
            "camera": backend.camera,
            "violation_confidence": app.state.detector.violation_confidence,
        }

    async def close(app: FastAPI) -> None:
        detector = getattr(app.state, "detector", None)
        if detector is not None:
            await detector.batcher.close()
        backend = getattr(app.state, "backend", None)
        if backend is not None:
            await asyncio.to_thread(backend.close)

    return build_app(
        "detector",
        settings,
        routers=[router],
        load=load,
        close=close,
        description=DESCRIPTION,
        models=[DetectRequest, DescribeRequest],
    )


def app_factory() -> FastAPI:
    """``python -m services.common.serve services.detector.main:app_factory``: settings from the environment."""
    return create_app()
