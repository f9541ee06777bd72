"""Orchestrator app factory and lifespan; its "backend" is the store, the event writer and the
service clients."""

from collections.abc import Callable

import httpx
from fastapi import FastAPI

from orchestrator.api import router
from orchestrator.clients import DetectorClient, PlannerClient, RetryPolicy, SimClient
from orchestrator.config import OrchestratorSettings, get_settings
from orchestrator.engine import EpisodeServices
from orchestrator.events import EventBus
from orchestrator.manager import EpisodeMetrics, TaskManager
from orchestrator.store import TaskStore
from schemas.orchestrator import TaskCreate
from services.common.app import build_app

ServicesFactory = Callable[[TaskCreate], EpisodeServices]


class HttpServices:
    """One pooled httpx client per service URL, shared by every episode."""

    def __init__(self, settings: OrchestratorSettings) -> None:
        self.retry = RetryPolicy(settings.retries, settings.backoff_base_s, settings.backoff_max_s)
        limits = httpx.Limits(max_connections=64, max_keepalive_connections=32)
        self.http = {
            name: httpx.AsyncClient(base_url=url, limits=limits)
            for name, url in (
                ("planner", settings.planner_url),
                ("detector", settings.detector_url),
                ("sim", settings.sim_url),
            )
        }
        self.services = EpisodeServices(
            planner=PlannerClient(self.http["planner"], timeout_s=settings.planner_timeout_s, retry=self.retry),
            detector=DetectorClient(self.http["detector"], timeout_s=settings.detector_timeout_s, retry=self.retry),
            sim=SimClient(self.http["sim"], timeout_s=settings.sim_timeout_s, retry=self.retry),
        )

    def __call__(self, request: TaskCreate) -> EpisodeServices:
        return self.services

    async def aclose(self) -> None:
        for client in self.http.values():
            await client.aclose()


def create_app(settings: OrchestratorSettings | None = None, services: ServicesFactory | None = None) -> FastAPI:
    settings = settings or get_settings()

    async def load(app: FastAPI) -> dict:
        store = TaskStore(settings.db_path)
        await store.open()
        app.state.store = store
        bus = EventBus(store)
        bus.writer.start()
        app.state.http_services = None if services is not None else HttpServices(settings)
        manager = TaskManager(
            settings, store, bus, services or app.state.http_services, EpisodeMetrics(app.state.metrics)
        )
        app.state.manager = manager
        interrupted = await manager.recover()
        return {"backend": "sqlite", "db_path": settings.db_path, "interrupted_on_start": len(interrupted)}

    async def close(app: FastAPI) -> None:
        manager = getattr(app.state, "manager", None)
        if manager is not None:
            await manager.shutdown()
            await manager.bus.writer.stop()
        if getattr(app.state, "http_services", None) is not None:
            await app.state.http_services.aclose()
        if getattr(app.state, "store", None) is not None:
            await app.state.store.close()

    return build_app("orchestrator", settings, routers=[router], load=load, close=close)


def app_factory() -> FastAPI:
    """``uvicorn --factory orchestrator.main:app_factory``: settings from the environment."""
    return create_app()
