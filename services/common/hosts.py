"""Refuse a request whose Host header is missing, malformed or not trusted, as problem JSON.

Starlette's ``TrustedHostMiddleware`` decides (DNS rebinding: a page on another origin reaching a
service on loopback), but answers its refusal as ``text/plain``; every other refusal of the
services is RFC 9457 problem JSON naming the field, so a client has one error shape to read. The
decision stays Starlette's: a request it lets through reaches the app and marks its scope; one it
refuses never does, and its plain-text answer is replaced.
"""

from starlette.datastructures import Headers
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from schemas.problem import FieldError, Problem
from services.common.errors import problem_response

_ADMITTED = "doremi.host_admitted"  # scope key: the check let this request through


class TrustedHostProblemMiddleware(TrustedHostMiddleware):
    """``TrustedHostMiddleware`` with its 400 as problem JSON (field ``host``, and why)."""

    def __init__(self, app: ASGIApp, allowed_hosts: list[str]) -> None:
        self.inner = app
        super().__init__(self._admitted, allowed_hosts=allowed_hosts)

    async def _admitted(self, scope: Scope, receive: Receive, send: Send) -> None:
        scope[_ADMITTED] = True
        await self.inner(scope, receive, send)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await super().__call__(scope, receive, send)
            return

        async def answer(message: Message) -> None:
            if scope.get(_ADMITTED):
                await send(message)
            elif message["type"] == "http.response.body" and not message.get("more_body", False):
                await problem_response(_refusal(scope))(scope, receive, send)

        await super().__call__(scope, receive, answer)


def _refusal(scope: Scope) -> Problem:
    header = Headers(scope=scope).get("host")
    reason = (
        f"{header!r} is not among the service's trusted hosts (its *_TRUSTED_HOSTS setting)"
        if header
        else "the Host header is missing or empty"
    )
    return Problem(
        title="Untrusted host",
        status=400,
        detail=f"host: {reason}",
        instance=scope.get("path"),
        errors=[FieldError(field="host", reason=reason)],
    )
