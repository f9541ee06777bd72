"""The shared request path of the service clients: timeouts, bounded backoff, problem JSON.

Retry policy (the fault policy of the orchestrator): only what is safe and worth repeating.

- a refused connection (the request never left) is retried for every call;
- a *safe* call (idempotent: planning, detection, frames, state, checks, abort, close) is also
  retried after a dropped connection or a 503 answer (the service is loading);
- an *overloaded* answer (a 503 problem of type :data:`OVERLOADED`, with ``Retry-After``: the
  detector's queue is full) is never retried: a retry would only add to the queue; the call
  fails at once and a monitor counts the tick missed (never a pass);
- an *unsafe* call (it changes the world: create a session, start a skill, step the sim) is
  retried only when the connection could not be opened;
- a timeout is never retried: the timeout is the whole budget of the call (a plan that took
  longer would take as long again); nor is any other answer: a 4xx (the request is wrong), a
  500 or a 502 (the service or its upstream failed on this request) fail the call at once.

Retries wait ``backoff_base_s``, doubling up to ``backoff_max_s``, at most ``retries`` times.
"""

import asyncio
import itertools
import logging
import time
from contextvars import ContextVar
from dataclasses import dataclass, field
from typing import Any

import httpx

log = logging.getLogger("doremi.orchestrator.clients")

RETRYABLE_STATUS = frozenset({503})
OVERLOADED = "https://doremi.dev/problems/overloaded"


@dataclass(frozen=True)
class RetryPolicy:
    """How often and how patiently a safe call is retried. Its values have one home, the
    ``retries`` / ``backoff_*`` settings of ``OrchestratorSettings``; ``orchestrator.stack.CallPolicy``
    makes it from them."""

    retries: int
    backoff_base_s: float
    backoff_max_s: float

    def delay(self, attempt: int) -> float:
        return min(self.backoff_max_s, self.backoff_base_s * (2**attempt))


@dataclass
class CallsInFlight:
    """The service calls one episode is waiting on (retries included), so a wall-clock bound that
    runs out can name the service that hung. An episode sets one in :data:`CALLS_IN_FLIGHT`; the
    tasks it starts share it (a context is copied, the object is the same)."""

    calls: dict[int, tuple[str, str, float]] = field(default_factory=dict)
    _ids: itertools.count = field(default_factory=itertools.count)

    def begin(self, service: str, operation: str) -> int:
        call = next(self._ids)
        self.calls[call] = (service, operation, time.monotonic())
        return call

    def end(self, call: int) -> None:
        self.calls.pop(call, None)

    def oldest(self) -> tuple[str, str, float] | None:
        """(service, operation, seconds waited) of the call waited on longest, or None."""
        if not self.calls:
            return None
        service, operation, started = min(self.calls.values(), key=lambda c: c[2])
        return service, operation, time.monotonic() - started


CALLS_IN_FLIGHT: ContextVar[CallsInFlight | None] = ContextVar("calls_in_flight", default=None)


class ServiceCallError(Exception):
    """A call to a service that failed for good (after the retries its policy allows)."""

    def __init__(
        self, service: str, operation: str, detail: str, *, status: int | None = None, problem: dict | None = None
    ) -> None:
        super().__init__(f"{service} {operation} failed: {detail}")
        self.service = service
        self.operation = operation
        self.detail = detail
        self.status = status
        self.problem = problem
        """The service's problem JSON, when it answered one."""

    def field_reason(self, field: str) -> str | None:
        """The reason the service gave for ``field`` (its problem's ``errors``), if it named it."""
        for error in (self.problem or {}).get("errors") or []:
            if isinstance(error, dict) and error.get("field") == field:
                return str(error.get("reason"))
        return None


def is_overloaded(response: httpx.Response) -> bool:
    """A 503 that sheds load (the service's queue is full), not one of a service still loading."""
    if response.status_code != 503:
        return False
    try:
        body = response.json()
    except ValueError:
        return False
    return isinstance(body, dict) and body.get("type") == OVERLOADED


def _problem_detail(response: httpx.Response) -> str:
    try:
        body = response.json()
    except ValueError:
        return f"HTTP {response.status_code}: {response.text[:200]}"
    if isinstance(body, dict):
        parts = [str(body.get(k)) for k in ("title", "detail") if body.get(k)]
        return f"HTTP {response.status_code}: {' - '.join(parts) or body}"
    return f"HTTP {response.status_code}: {body}"


def _problem_body(response: httpx.Response) -> dict | None:
    try:
        body = response.json()
    except ValueError:
        return None
    return body if isinstance(body, dict) else None


class ServiceClient:
    """Base of the three clients; ``http`` may be any ``httpx.AsyncClient`` (a real URL or ASGI)."""

    service = "service"

    def __init__(self, http: httpx.AsyncClient, *, timeout_s: float, retry: RetryPolicy) -> None:
        self.http = http
        self.timeout_s = timeout_s
        self.retry = retry
        self.retries_done = 0

    async def backend(self) -> str | None:
        """The backend the service runs (its /readyz ``backend``), or None when it cannot say now."""
        try:
            response = await self.request("GET", "/readyz", operation="readyz", safe=True)
            backend = response.json().get("backend")
        except (ServiceCallError, ValueError, AttributeError):
            return None
        return backend if isinstance(backend, str) else None

    async def request(
        self, method: str, path: str, *, operation: str, safe: bool, timeout_s: float | None = None, **kwargs: Any
    ) -> httpx.Response:
        tracker = CALLS_IN_FLIGHT.get()
        call = tracker.begin(self.service, operation) if tracker is not None else None
        try:
            return await self._request(method, path, operation=operation, safe=safe, timeout_s=timeout_s, **kwargs)
        finally:
            if tracker is not None:
                tracker.end(call)

    async def _request(
        self, method: str, path: str, *, operation: str, safe: bool, timeout_s: float | None, **kwargs: Any
    ) -> httpx.Response:
        attempt = 0
        while True:
            timeout = timeout_s or self.timeout_s
            try:
                # asyncio's timeout as well as httpx's: in-process (ASGI) transports enforce none
                async with asyncio.timeout(timeout):
                    response = await self.http.request(method, path, timeout=timeout, **kwargs)
            except (httpx.ConnectError, httpx.ConnectTimeout) as exc:
                failure = f"cannot connect: {exc!r}"
            except (httpx.TimeoutException, TimeoutError) as exc:
                detail = f"{type(exc).__name__}: {exc}" if str(exc) else f"{type(exc).__name__} after {timeout} s"
                raise ServiceCallError(self.service, operation, f"{detail} (timeout {timeout} s)") from exc
            except httpx.TransportError as exc:
                failure = f"{type(exc).__name__}: {exc}"
                if not safe:
                    raise ServiceCallError(self.service, operation, failure) from exc
            else:
                if response.status_code < 400:
                    return response
                if response.status_code not in RETRYABLE_STATUS or not safe or is_overloaded(response):
                    raise ServiceCallError(
                        self.service,
                        operation,
                        _problem_detail(response),
                        status=response.status_code,
                        problem=_problem_body(response),
                    )
                failure = _problem_detail(response)
            if attempt >= self.retry.retries:
                raise ServiceCallError(self.service, operation, f"{failure} (after {attempt} retries)")
            delay = self.retry.delay(attempt)
            log.warning("%s %s failed (%s); retry %d in %.3f s", self.service, operation, failure, attempt + 1, delay)
            self.retries_done += 1
            attempt += 1
            await asyncio.sleep(delay)
