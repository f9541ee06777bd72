"""Refuse a request whose Host header is missing, malformed or not trusted, as problem JSON.

Starlette's ``TrustedHostMiddleware`` does the check (DNS rebinding: a page on another origin
reaching a service on loopback), but answers its refusal as ``text/plain``; every other refusal of
the services is RFC 9457 problem JSON naming the field, so a client has one error shape to read.
"""

from starlette.datastructures import Headers
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.types import Receive, Scope, Send

from schemas.problem import FieldError, Problem
from services.common.errors import problem_response


class TrustedHostProblemMiddleware(TrustedHostMiddleware):
    """``TrustedHostMiddleware`` with its 400 as problem JSON (field ``host``, and why)."""

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and not self.allow_any:
            reason = self._refusal(Headers(scope=scope).get("host"))
            if reason is not None:
                problem = Problem(
                    title="Untrusted host",
                    status=400,
                    detail=f"host: {reason}",
                    instance=scope.get("path"),
                    errors=[FieldError(field="host", reason=reason)],
                )
                await problem_response(problem)(scope, receive, send)
                return
        await super().__call__(scope, receive, send)

    def _refusal(self, header: str | None) -> str | None:
        """Why the Host header is refused (None: it names a trusted host), as the parent decides it."""
        if not header:
            return "the Host header is missing or empty"
        host = header.rsplit(":", 1)[0] if not header.endswith("]") else header
        host = host.strip("[]").lower()
        if not host or any(c.isspace() for c in header):
            return "the Host header is malformed"
        for pattern in self.allowed_hosts:
            if host == pattern or (pattern.startswith("*") and host.endswith(pattern[1:])):
                return None
        return f"{host!r} is not among the service's trusted hosts (its *_TRUSTED_HOSTS setting)"
