"""Admission of realtime episodes: no more at once than the detector can answer every Δt.

A realtime episode asks the detector about one frame every Δt of sim time, ``realtime_rate / Δt``
frames per wall second, and a tick the detector answers late is missed. Started beyond the
detector's throughput, every episode misses ticks and runs nearly unmonitored. So a realtime
episode with a detector (``clock="realtime"``, ``detector="service"``) waits, queued, until its
frames fit the detector's budget in frames per second:

- ``ORCH_REALTIME_CAPACITY`` episodes at the paper's Δt = 0.2 s, when configured;
- else measured: the ``frames_per_s`` the detector reports on its ``/readyz`` (its batched
  forward timed at load) × the replicas in ``ORCH_DETECTOR_URL`` × ``detector_utilisation``.

One episode is always admitted when none runs, so a task heavier than the whole budget still runs,
alone. Fast-clock episodes and oracle episodes do not wait: the world waits for their detector.
"""

import asyncio
import logging
from collections.abc import AsyncIterator, Awaitable, Callable
from contextlib import asynccontextmanager

from orchestrator.clients.replicas import split_urls
from orchestrator.config import OrchestratorSettings
from schemas.orchestrator import TaskCreate

log = logging.getLogger("doremi.orchestrator.admission")

PAPER_PERIOD_S = 0.2
"""Δt of the paper's monitor (4.3): the unit of ``ORCH_REALTIME_CAPACITY``."""

FramesPerSecond = Callable[[], Awaitable[float | None]]


def needs_detector_slot(request: TaskCreate) -> bool:
    return request.clock == "realtime" and request.detector == "service"


class RealtimeAdmission:
    def __init__(self, settings: OrchestratorSettings) -> None:
        self.settings = settings
        self.budget: float | None = None  # frames per wall second; known once configured or measured
        if settings.realtime_capacity is not None:
            self.budget = settings.realtime_capacity / PAPER_PERIOD_S
        self.load = 0.0  # frames per second of the admitted episodes
        self.admitted = 0
        self._changed = asyncio.Condition()

    def cost(self, request: TaskCreate) -> float:
        """Frames per wall second the episode asks the detector for."""
        return self.settings.realtime_rate / request.detector_period_s

    async def _measured_budget(self, frames_per_s: FramesPerSecond) -> float | None:
        if self.budget is None:
            measured = await frames_per_s()
            if measured is None:
                log.warning("the detector reports no frames_per_s: realtime episodes are not limited beyond slots")
                return None
            replicas = len(split_urls(self.settings.detector_url))
            self.budget = measured * replicas * self.settings.detector_utilisation
            log.info(
                "realtime admission: %.1f frames/s (%.1f measured × %d replica(s) × %g), %d episodes at Δt = %g s",
                self.budget,
                measured,
                replicas,
                self.settings.detector_utilisation,
                int(self.budget * PAPER_PERIOD_S / self.settings.realtime_rate),
                PAPER_PERIOD_S,
            )
        return self.budget

    @asynccontextmanager
    async def slot(self, request: TaskCreate, frames_per_s: FramesPerSecond) -> AsyncIterator[None]:
        """Wait (the task stays queued) until the episode's frames fit the detector's budget."""
        if not needs_detector_slot(request):
            yield
            return
        budget = await self._measured_budget(frames_per_s)
        cost = self.cost(request)
        async with self._changed:
            await self._changed.wait_for(
                lambda: budget is None or self.admitted == 0 or self.load + cost <= budget + 1e-9
            )
            self.load += cost
            self.admitted += 1
        try:
            yield
        finally:
            async with self._changed:
                self.load -= cost
                self.admitted -= 1
                self._changed.notify_all()
