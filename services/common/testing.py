"""Helpers for in-process tests: run an app's lifespan, wait for its backend, talk to it."""

from collections.abc import AsyncIterator, Iterator
from contextlib import asynccontextmanager, contextmanager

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


@contextmanager
def serving_on_loopback(app: FastAPI) -> Iterator[str]:
    """Serve ``app`` with a real uvicorn server on a free 127.0.0.1 port in a thread; yield its URL."""
    import socket
    import threading
    import time

    import uvicorn

    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    while not server.started:
        if not thread.is_alive():
            raise RuntimeError(f"the server on 127.0.0.1:{port} did not start")
        time.sleep(0.01)
    try:
        yield f"http://127.0.0.1:{port}"
    finally:
        server.should_exit = True
        thread.join(timeout=10)
