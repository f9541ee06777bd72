"""Helpers for in-process tests: run an app's lifespan, wait for its backend, talk to it."""

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

import httpx
from fastapi import FastAPI


@asynccontextmanager
async def running_app(
    app: FastAPI, *, base_url: str = "http://testserver", wait_ready: bool = True
) -> AsyncIterator[httpx.AsyncClient]:
    """Enter the lifespan (ASGITransport does not), wait for the backend load, yield a client."""
    async with app.router.lifespan_context(app):
        if wait_ready:
            await app.state.load_task
            if not app.state.ready:
                raise RuntimeError(app.state.not_ready_reason)
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url=base_url) as client:
            yield client
