"""Structured logs: one JSON object per line on stderr, and one line per HTTP request.

Every record carries ``ts``, ``level``, ``service``, ``logger`` and ``msg``; a request's line
(logger ``doremi.request``) adds ``method``, ``path``, ``status`` and ``duration_ms``. The level
is the service's ``*_LOG_LEVEL`` setting (default ``info``, which includes the request lines).
"""

import json
import logging
import sys
from datetime import UTC, datetime

from starlette.types import ASGIApp, Scope

from services.common.observed import ObservedRequests

REQUEST_LOGGER = "doremi.request"
REQUEST_FIELDS = ("method", "path", "status", "duration_ms", "client")
LEVELS = {"critical": 50, "error": 40, "warning": 30, "info": 20, "debug": 10, "trace": 5}


class JsonFormatter(logging.Formatter):
    """A log record as one JSON line; a traceback goes in ``exc``."""

    def __init__(self, service: str) -> None:
        super().__init__()
        self.service = service

    def format(self, record: logging.LogRecord) -> str:
        line = {
            "ts": datetime.fromtimestamp(record.created, UTC).isoformat(timespec="milliseconds"),
            "level": record.levelname.lower(),
            "service": self.service,
            "logger": record.name,
            "msg": record.getMessage(),
        }
        for name in REQUEST_FIELDS:
            if hasattr(record, name):
                line[name] = getattr(record, name)
        if record.exc_info:
            line["exc"] = self.formatException(record.exc_info)
        return json.dumps(line, default=str)


def configure_logging(service: str, level: str) -> None:
    """Send every logger (uvicorn's included) to stderr as JSON lines at ``level``."""
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(JsonFormatter(service))
    root = logging.getLogger()
    root.handlers[:] = [handler]
    root.setLevel(LEVELS[level])
    for name in ("uvicorn", "uvicorn.error", "uvicorn.access"):
        logger = logging.getLogger(name)
        logger.handlers[:] = []
        logger.propagate = True
    logging.getLogger("uvicorn.access").disabled = True  # the request log below replaces it


class RequestLogMiddleware(ObservedRequests):
    """Logs each request when its response has been sent (an event stream: when it closes)."""

    def __init__(self, app: ASGIApp) -> None:
        super().__init__(app)
        self.log = logging.getLogger(REQUEST_LOGGER)

    def finished(self, scope: Scope, status: int, seconds: float) -> None:
        duration_ms = round(seconds * 1000, 2)
        method, path = scope.get("method", ""), scope.get("path", "")
        client = scope.get("client")
        self.log.info(
            "%s %s %d %.2f ms",
            method,
            path,
            status,
            duration_ms,
            extra={
                "method": method,
                "path": path,
                "status": status,
                "duration_ms": duration_ms,
                "client": f"{client[0]}:{client[1]}" if client else None,
            },
        )
