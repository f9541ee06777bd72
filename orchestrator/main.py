"""Orchestrator app factory and lifespan; its "backend" is the store, the event writer and the
service clients (``orchestrator/stack.py``, on the configured URLs, shared by every episode)."""

from collections.abc import Callable
from contextlib import AsyncExitStack
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import RedirectResponse
from fastapi.staticfiles import StaticFiles

from orchestrator.api import router
from orchestrator.config import OrchestratorSettings, get_settings
from orchestrator.engine import EpisodeServices
from orchestrator.events import EventBus
from orchestrator.manager import EpisodeMetrics, TaskManager
from orchestrator.stack import configured_urls, open_stack
from orchestrator.store import TaskStore
from schemas.orchestrator import EpisodeEvent, TaskCreate
from services.common.app import build_app

ServicesFactory = Callable[[TaskCreate], EpisodeServices]

DESCRIPTION = (
    "The DoReMi orchestrator: episodes submitted as tasks (`POST /v1/tasks`, 202 with links to the task, its "
    "event stream and, with `record_video`, its film), run by a policy over the planner, detector and sim "
    "services; results in SQLite, events as server-sent events. Errors are problem JSON (RFC 9457)."
)
DASHBOARD_DIR = Path(__file__).parent / "dashboard"
"""The dashboard's static files (HTML, CSS, JavaScript modules), served as they are at ``/ui/``."""


def create_app(settings: OrchestratorSettings | None = None, services: ServicesFactory | None = None) -> FastAPI:
    """``services`` gives each task its clients (tests); by default one stack on the configured
    URLs (``ORCH_PLANNER_URL`` ...) serves every task, opened on start-up and closed on shutdown."""
    settings = settings or get_settings()
    settings.service_bearer()  # an unreadable or malformed ORCH_SERVICE_TOKEN stops the start, naming it

    async def load(app: FastAPI) -> dict:
        store = TaskStore(settings.db_path)
        await store.open()
        app.state.store = store
        bus = EventBus(store)
        bus.writer.start()
        factory = services
        app.state.service_stack = None
        if factory is None:
            app.state.service_stack = AsyncExitStack()
            shared = await app.state.service_stack.enter_async_context(
                open_stack(settings, urls=configured_urls(settings))
            )
            factory = lambda request: shared  # noqa: E731
        manager = TaskManager(settings, store, bus, factory, EpisodeMetrics(app.state.metrics))
        app.state.manager = manager
        interrupted = await manager.recover()
        return {"backend": "sqlite", "interrupted_on_start": len(interrupted)}

    async def close(app: FastAPI) -> None:
        manager = getattr(app.state, "manager", None)
        if manager is not None:
            await manager.shutdown()
            await manager.bus.writer.stop()
        if getattr(app.state, "service_stack", None) is not None:
            await app.state.service_stack.aclose()
        if getattr(app.state, "store", None) is not None:
            await app.state.store.close()

    app = build_app(
        "orchestrator",
        settings,
        routers=[router],
        load=load,
        close=close,
        description=DESCRIPTION,
        models=[EpisodeEvent],
    )
    app.mount("/ui", StaticFiles(directory=DASHBOARD_DIR, html=True), name="dashboard")
    app.add_api_route("/", lambda: RedirectResponse("/ui/"), include_in_schema=False)
    return app


def app_factory() -> FastAPI:
    """``python -m services.common.serve orchestrator.main:app_factory``: settings from the environment."""
    return create_app()
