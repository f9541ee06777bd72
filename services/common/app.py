"""Build a service app: problem JSON, body limit, metrics, health, and a background backend load.

The backend loads in a background task started by the lifespan, so ``/healthz`` answers at once
and ``/readyz`` answers 503 until the load finishes (a 13B model takes minutes on a GPU host).
Routes come from ``services.common.routes.service_router`` (they wait for the backend and
document their problems). ``/docs`` (Swagger UI) and ``/redoc`` are served from the files of the
``fastapi-offline`` package, so they work without a network.
"""

import asyncio
import logging
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from contextlib import asynccontextmanager
from typing import Any

from fastapi import APIRouter, FastAPI
from fastapi_offline import FastAPIOffline
from pydantic import BaseModel

from services.common.auth import credentials_of, trusted_hosts_of
from services.common.errors import install_problem_handlers
from services.common.health import health_router
from services.common.hosts import TrustedHostProblemMiddleware
from services.common.limits import BodySizeLimitMiddleware
from services.common.logs import RequestLogMiddleware
from services.common.metrics import MetricsMiddleware, ServiceMetrics, metrics_router
from services.common.openapi import install_openapi
from services.common.settings import ServiceSettings
from services.common.threads import apply_torch_threads, limit_threads

Loader = Callable[[FastAPI], Awaitable[dict[str, Any] | None]]
Closer = Callable[[FastAPI], Awaitable[None]]
Checker = Callable[[FastAPI], Awaitable[dict[str, Any]]]

log = logging.getLogger("doremi.service")


def build_app(
    service_name: str,
    settings: ServiceSettings,
    *,
    routers: Sequence[APIRouter],
    load: Loader,
    close: Closer | None = None,
    check: Checker | None = None,
    version: str = "0.1.0",
    description: str = "",
    models: Sequence[type[BaseModel]] = (),
) -> FastAPI:
    """Assemble a service.

    ``load(app)`` builds the backend (put it on ``app.state``) and returns a dict shown by
    ``/readyz``; run blocking work inside it with ``asyncio.to_thread``. ``close(app)`` runs
    on shutdown. ``check(app)``, once loaded, runs on every ``/readyz`` (a remote backend asks
    its endpoint): its dict joins the answer, an exception makes it a 503 naming the reason.
    ``description`` heads the OpenAPI document; ``models`` adds schemas that a route names only
    inside a multipart part.
    """
    limit_threads(settings.threads)

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.ready = False
        app.state.not_ready_reason = "backend is loading"
        app.state.load_task = asyncio.create_task(_load(app), name=f"{service_name}-load")
        try:
            yield
        finally:
            if not app.state.load_task.done():
                app.state.load_task.cancel()
                try:
                    await app.state.load_task
                except (asyncio.CancelledError, Exception):
                    pass
            if close is not None:
                await close(app)

    async def _load(app: FastAPI) -> None:
        start = time.perf_counter()
        try:
            info = await load(app) or {}
        except Exception as exc:  # the service stays up and says why it is not ready
            log.exception("%s backend failed to load", service_name)
            app.state.not_ready_reason = f"backend failed to load: {type(exc).__name__}: {exc}"
            app.state.load_error = exc
            return
        if "torch" in __import__("sys").modules:
            apply_torch_threads(settings.threads)
        app.state.ready_info = {**info, "load_s": round(time.perf_counter() - start, 3)}
        app.state.ready = True
        app.state.not_ready_reason = None
        log.info("%s ready: %s", service_name, app.state.ready_info)

    app = FastAPIOffline(title=f"DoReMi {service_name}", version=version, lifespan=lifespan)
    install_openapi(app, description, models)
    app.state.service_name = service_name
    app.state.check = check
    app.state.settings = settings
    app.state.credentials = credentials_of(settings)
    app.state.ready = False
    app.state.metrics = ServiceMetrics(service_name)
    install_problem_handlers(app)
    app.add_middleware(MetricsMiddleware, metrics=app.state.metrics)
    app.add_middleware(BodySizeLimitMiddleware, max_body_bytes=settings.max_body_bytes)
    app.add_middleware(RequestLogMiddleware)
    app.add_middleware(TrustedHostProblemMiddleware, allowed_hosts=trusted_hosts_of(settings))
    app.include_router(health_router())
    app.include_router(metrics_router())
    for router in routers:
        app.include_router(router)
    return app
