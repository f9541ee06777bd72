"""Replicas of a stateless service (the detector, the planner): requests spread over the healthy ones.

``ORCH_DETECTOR_URL=http://a:8102,http://b:8102`` gives a service several base URLs. One
:class:`ReplicaTransport` under the service's httpx client sends each request to the next replica
in turn, skipping those that failed within ``cooldown_s`` (passive health: a replica is healthy
until a connection to it fails, and is tried again once its cool-down is over):

- a connection that cannot be opened (the replica is down; the request never left) goes to the
  next replica at once, within the same call;
- a connection that drops mid-request (the replica died while answering) marks it down and
  fails the attempt; the client's fault policy (``base.py``) retries a safe call, which the next
  healthy replica answers. So one replica dying mid-episode costs a monitor at most one tick;
- an *overloaded* answer (a 503 problem of type ``OVERLOADED``: the replica's queue is full, it
  refused the request before doing any of it) goes to the next replica within the same call; the
  last replica's answer is the call's, and the overloaded replica stays in turn (it sheds load, it
  is not down).

Only stateless services take replicas: a sim session lives in one sim process.
"""

import itertools
import logging
import time
from dataclasses import dataclass

import httpx

from orchestrator.clients.base import is_overloaded

log = logging.getLogger("doremi.orchestrator.replicas")


def split_urls(value: str) -> list[str]:
    """'http://a:8102, http://b:8102' → its URLs; each must be an absolute http(s) URL."""
    urls = [u.strip() for u in value.split(",") if u.strip()]
    for url in urls:
        if httpx.URL(url).scheme not in ("http", "https"):
            raise ValueError(f"{url!r} is not an http(s) URL")
    return urls


@dataclass
class Replica:
    url: httpx.URL
    down_until: float = 0.0

    def healthy(self, now: float) -> bool:
        return now >= self.down_until


class ReplicaTransport(httpx.AsyncBaseTransport):
    def __init__(self, urls: list[str], *, limits: httpx.Limits, cooldown_s: float) -> None:
        if not urls:
            raise ValueError("no replica URL given")
        self.replicas = [Replica(httpx.URL(u)) for u in urls]
        self.cooldown_s = cooldown_s
        self.transport = httpx.AsyncHTTPTransport(limits=limits)
        self._turn = itertools.count()

    def _order(self) -> list[Replica]:
        """This request's replicas: the healthy ones from the next in turn, then those cooling down
        (soonest back first), so a service whose replicas all failed is still tried."""
        now = time.monotonic()
        start = next(self._turn) % len(self.replicas)
        ring = self.replicas[start:] + self.replicas[:start]
        healthy = [r for r in ring if r.healthy(now)]
        return healthy + sorted((r for r in ring if not r.healthy(now)), key=lambda r: r.down_until)

    def _mark_down(self, replica: Replica, exc: Exception) -> None:
        if replica.healthy(time.monotonic()):
            log.warning("replica %s failed (%r); skipped for %.1f s", replica.url, exc, self.cooldown_s)
        replica.down_until = time.monotonic() + self.cooldown_s

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        refused: Exception | None = None
        order = self._order()
        for i, replica in enumerate(order):
            routed = _routed(request, replica.url)
            try:
                response = await self.transport.handle_async_request(routed)
                if response.status_code == 503 and i < len(order) - 1:
                    await response.aread()
                    if is_overloaded(response):
                        continue  # refused before any work: another replica may take it
                return response
            except (httpx.ConnectError, httpx.ConnectTimeout) as exc:
                self._mark_down(replica, exc)  # never sent: the next replica may answer it
                refused = exc
            except httpx.TransportError as exc:
                self._mark_down(replica, exc)  # perhaps half-done: the caller's fault policy decides
                raise
        assert refused is not None
        raise refused

    async def aclose(self) -> None:
        await self.transport.aclose()


def _routed(request: httpx.Request, base: httpx.URL) -> httpx.Request:
    """``request`` (made on the client's placeholder base URL) sent to the replica at ``base``."""
    url = base.copy_with(path=base.path.rstrip("/") + request.url.path, query=request.url.query or None)
    headers = request.headers.copy()
    headers["host"] = url.netloc.decode("ascii")
    return httpx.Request(request.method, url, headers=headers, stream=request.stream, extensions=request.extensions)
