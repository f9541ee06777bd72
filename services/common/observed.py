"""An ASGI middleware that watches each HTTP request to its end: the status it was answered with and
how long it took. The request log (``logs.py``) and the request metrics (``metrics.py``) are two
ways of reporting the same observation."""

import time

from starlette.types import ASGIApp, Message, Receive, Scope, Send


class ObservedRequests:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        start = time.perf_counter()
        status = 500  # what an exception that escapes the app becomes

        async def send_wrapper(message: Message) -> None:
            nonlocal status
            if message["type"] == "http.response.start":
                status = message["status"]
            await send(message)

        try:
            await self.app(scope, receive, send_wrapper)
        finally:
            self.finished(scope, status, time.perf_counter() - start)

    def finished(self, scope: Scope, status: int, seconds: float) -> None:
        """Report one request, once its response has been sent (an event stream: once it closed)."""
        raise NotImplementedError
