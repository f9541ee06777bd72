"""Refuse oversized request bodies with a 413 problem before the app reads them."""

import json

from starlette.types import ASGIApp, Message, Receive, Scope, Send

from schemas.problem import PROBLEM_MEDIA_TYPE


class BodySizeLimitMiddleware:
    """Pure ASGI middleware: checks Content-Length up front; a body without one (chunked) is
    read here up to the limit before the app sees it.

    A body over ``max_body_bytes`` gets ``413`` problem JSON naming the limit; the app never
    sees a partial body.
    """

    def __init__(self, app: ASGIApp, max_body_bytes: int) -> None:
        self.app = app
        self.max_body_bytes = max_body_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = _content_length(scope)
        if declared is not None and declared > self.max_body_bytes:
            await self._refuse(scope, send, declared)
            return

        if declared is None:
            # Chunked upload: read it here (bounded), so the app never parses a partial body.
            messages: list[Message] = []
            received = 0
            while True:
                message = await receive()
                messages.append(message)
                if message["type"] != "http.request":
                    break
                received += len(message.get("body", b""))
                if received > self.max_body_bytes:
                    await self._refuse(scope, send, received)
                    return
                if not message.get("more_body", False):
                    break
            replay = iter(messages)

            async def replay_receive() -> Message:
                try:
                    return next(replay)
                except StopIteration:
                    return await receive()

            await self.app(scope, replay_receive, send)
            return
        await self.app(scope, receive, send)

    async def _refuse(self, scope: Scope, send: Send, size: int) -> None:
        body = json.dumps(
            {
                "type": "https://doremi.dev/problems/body-too-large",
                "title": "Request body too large",
                "status": 413,
                "detail": f"body of {size} bytes exceeds the limit of {self.max_body_bytes} bytes (max_body_bytes)",
                "instance": scope.get("path"),
                "errors": [{"field": "body", "reason": f"larger than max_body_bytes={self.max_body_bytes}"}],
            }
        ).encode()
        await send(
            {
                "type": "http.response.start",
                "status": 413,
                "headers": [
                    (b"content-type", PROBLEM_MEDIA_TYPE.encode()),
                    (b"content-length", str(len(body)).encode()),
                    (b"connection", b"close"),
                ],
            }
        )
        await send({"type": "http.response.body", "body": body})


def _content_length(scope: Scope) -> int | None:
    for name, value in scope.get("headers", []):
        if name == b"content-length":
            try:
                return int(value)
            except ValueError:
                return None
    return None
