"""Sim app factory and lifespan; the 'backend' load proves offscreen rendering works."""

import asyncio
import contextlib
import logging

from fastapi import FastAPI

from services.common.app import build_app
from services.sim.api import reap_expired, router
from services.sim.config import SimSettings, get_settings
from services.sim.metrics import SimMetrics
from services.sim.render import FrameRenderer
from services.sim.scenes import SCENES
from services.sim.sessions import SessionManager

DESCRIPTION = (
    "The DoReMi sim (MuJoCo, paper 5.1, 5.2): sessions of a task, skills started on them, sim time advanced by "
    "`POST /v1/sessions/{id}/step` (`dt_s`), frames, ground-truth state and constraint checks. A session's "
    "`admissible_skills` and `admissible_constraints` are what the planner takes. Errors are problem JSON (RFC 9457)."
)

log = logging.getLogger("doremi.sim")


async def _reaper(app: FastAPI, every_s: float) -> None:
    """Close expired sessions every ``every_s`` (a quarter of the lease, at most 5 s)."""
    while True:
        await asyncio.sleep(every_s)
        try:
            await reap_expired(app)
        except Exception:
            log.exception("reaping expired sessions failed")


def create_app(settings: SimSettings | None = None) -> FastAPI:
    settings = settings or get_settings()

    async def load(app: FastAPI) -> dict:
        renderer = FrameRenderer(settings.max_renderers)
        app.state.renderer = renderer
        info = await renderer.run(renderer.self_test)
        app.state.sessions = SessionManager(settings)
        app.state.sim_metrics = SimMetrics(app.state.metrics)
        every_s = min(settings.session_lease_s / 4, 5.0)
        app.state.reaper = asyncio.create_task(_reaper(app, every_s), name="sim-session-reaper")
        return {"backend": "mujoco", "model": f"mujoco-{info['mujoco']}", "gl": info["gl"], "scenes": SCENES.names()}

    async def close(app: FastAPI) -> None:
        reaper = getattr(app.state, "reaper", None)
        if reaper is not None:
            reaper.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await reaper
        sessions = getattr(app.state, "sessions", None)
        renderer = getattr(app.state, "renderer", None)
        if sessions is not None:
            sessions.close_all()
        if renderer is not None:
            renderer.close()

    return build_app("sim", settings, routers=[router], load=load, close=close, description=DESCRIPTION)


def app_factory() -> FastAPI:
    """``python -m services.common.serve services.sim.main:app_factory``: settings from the environment."""
    return create_app()
