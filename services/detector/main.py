"""Detector app factory and lifespan."""

import asyncio

from fastapi import FastAPI

from schemas.detector import DescribeRequest, DetectRequest
from services.common.app import build_app
from services.detector.api import router
from services.detector.backends.base import DetectorBackend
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
        scene_backends = [
            await asyncio.to_thread(load_scene_backend, factory, settings, scene, folder)
            for scene, folder in settings.scene_models_or_default().items()
        ]
        app.state.scene_backends = scene_backends
        detector = Detector(backend, settings, BatchMetrics(app.state.metrics), scene_backends=scene_backends)
        app.state.detector = detector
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
            "violation_confidence": detector.violation_confidence,
            # every loaded model: the scenes a request may name (empty: a general VLM, any scene)
            "trained_scenes": detector.trained_scenes,
            "scene_models": {
                b.trained_scene: {
                    "model": b.model_id,
                    "camera": b.camera,
                    "violation_confidence": detector.confidence_of(b),
                }
                for b in scene_backends
            },
            "allow_untrained_scene": settings.allow_untrained_scene,
        }

    async def close(app: FastAPI) -> None:
        detector = getattr(app.state, "detector", None)
        if detector is not None:
            for batcher in detector.batchers.values():
                await batcher.close()
        for backend in [getattr(app.state, "backend", None), *getattr(app.state, "scene_backends", [])]:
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


def load_scene_backend(factory, settings: DetectorSettings, scene: str, folder: str) -> DetectorBackend:
    """The weights in ``folder``, which must have been trained on ``scene``."""
    backend = factory(settings.model_copy(update={"model": folder, "scene_models": {}, "other_colours_model": "none"}))
    if backend.trained_scene != scene:
        raise ValueError(
            f"scene_models: the weights in {folder} were trained on {backend.trained_scene or 'no recorded'} "
            f"frames, not {scene}"
        )
    return backend


def app_factory() -> FastAPI:
    """``python -m services.common.serve services.detector.main:app_factory``: settings from the environment."""
    return create_app()
