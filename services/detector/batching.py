"""Dynamic batching: the frames of requests that arrive close together answered by one forward.

N realtime episodes each ask about one frame per 0.2 s tick; answered one by one they cost N
forwards, while one forward over N stacked frames costs little more than one (the model's fixed
cost per call is paid once, the layers run on larger matrices). So each request joins a queue,
and one worker takes from it up to ``max_batch`` frames, each with its own questions: the oldest
waits at most ``batch_window_ms`` for others to join (frames that queued while a forward ran go
at once), and one ``answer_frames`` forward of the backend answers them all.

The queue is bounded: a request that finds ``max_queue`` frames waiting is refused at once with a
503 problem and ``Retry-After`` (the orchestrator counts it a missed tick, never a pass) instead of
waiting behind work it would time out on. ``/metrics`` exports the queue depth, the batch sizes, the
time of each forward and the refusals.
"""

import asyncio
import logging
import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from services.common.errors import ServiceError
from services.common.metrics import ServiceMetrics
from services.detector.backends.base import DetectorBackend

log = logging.getLogger("doremi.detector.batching")

BATCH_BUCKETS = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64)


class BatchMetrics:
    def __init__(self, metrics: ServiceMetrics) -> None:
        self.service = metrics.service
        self.queue_depth = metrics.gauge("doremi_detector_queue_depth", "Frames waiting for a forward.")
        self.batch_size = metrics.histogram(
            "doremi_detector_batch_frames", "Frames answered by one forward.", buckets=BATCH_BUCKETS
        )
        self.forward_time = metrics.histogram(
            "doremi_detector_forward_seconds",
            "Wall time of one batched forward.",
            buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5),
        )
        self.refused = metrics.counter(
            "doremi_detector_refused_total", "Requests refused with a 503 because the queue was full."
        )


@dataclass
class _Waiting:
    image: np.ndarray
    questions: Sequence[str]
    future: asyncio.Future
    queued_at: float = field(default_factory=time.perf_counter)


class DetectionBatcher:
    """One queue and one worker per detector; forwards run one at a time, off the event loop."""

    def __init__(
        self,
        backend: DetectorBackend,
        *,
        window_s: float,
        max_batch: int,
        max_queue: int,
        lock: asyncio.Lock,
        metrics: BatchMetrics | None = None,
    ) -> None:
        self.backend = backend
        self.window_s = window_s
        self.max_batch = max_batch
        self.max_queue = max_queue
        self.lock = lock  # shared with /v1/describe: one forward at a time on the backend's threads
        self.metrics = metrics
        self._queue: deque[_Waiting] = deque()
        self._arrived = asyncio.Event()
        self._worker: asyncio.Task | None = None
        self._last_forward_s = 0.0
        self.busy = False  # a batch has been taken and is being answered

    @property
    def depth(self) -> int:
        """Frames waiting for a forward."""
        return len(self._queue)

    async def answer(self, image: np.ndarray, questions: Sequence[str]) -> list[float]:
        """P('yes') per question of ``image``, answered in the next batch; 503 when the queue is full."""
        if len(self._queue) >= self.max_queue:
            if self.metrics is not None:
                self.metrics.refused.labels(self.metrics.service).inc()
            raise ServiceError(
                503,
                "Detector overloaded",
                f"{len(self._queue)} frames are already waiting (max_queue={self.max_queue}); retry later",
                type_="https://doremi.dev/problems/overloaded",
                headers={"Retry-After": str(self.retry_after_s())},
            )
        waiting = _Waiting(image, questions, asyncio.get_running_loop().create_future())
        self._queue.append(waiting)
        self._set_depth()
        self._arrived.set()
        if self._worker is None or self._worker.done():
            self._worker = asyncio.create_task(self._work(), name="detector-batcher")
        return await waiting.future

    def retry_after_s(self) -> int:
        """Whole seconds (HTTP's unit) until the queue ahead has drained, at the last forward's pace; at least 1."""
        forwards = math.ceil(len(self._queue) / self.max_batch)
        return max(1, math.ceil(forwards * self._last_forward_s))

    async def close(self) -> None:
        if self._worker is not None:
            self._worker.cancel()
            await asyncio.gather(self._worker, return_exceptions=True)
        for waiting in self._queue:
            if not waiting.future.done():
                waiting.future.cancel()
        self._queue.clear()

    def _set_depth(self) -> None:
        if self.metrics is not None:
            self.metrics.queue_depth.labels(self.metrics.service).set(len(self._queue))

    async def _work(self) -> None:
        while True:
            while not self._queue:
                self._arrived.clear()
                await self._arrived.wait()
            await self._gather_window()
            batch = self._take()
            if batch:
                await self._forward(batch)

    async def _gather_window(self) -> None:
        """Wait until the oldest request has waited ``window_s`` or a full batch is queued."""
        while len(self._queue) < self.max_batch:
            left = self._queue[0].queued_at + self.window_s - time.perf_counter()
            if left <= 0:
                return
            self._arrived.clear()
            try:
                await asyncio.wait_for(self._arrived.wait(), timeout=left)
            except TimeoutError:
                return

    def _take(self) -> list[_Waiting]:
        batch: list[_Waiting] = []
        while self._queue and len(batch) < self.max_batch:
            waiting = self._queue.popleft()
            if not waiting.future.done():  # a request whose client went away is dropped
                batch.append(waiting)
        self._set_depth()
        return batch

    async def _forward(self, batch: list[_Waiting]) -> None:
        start = time.perf_counter()
        self.busy = True
        try:
            async with self.lock:
                answers = await asyncio.to_thread(self.backend.answer_frames, [(w.image, w.questions) for w in batch])
        except Exception as exc:  # every request of the batch gets the failure (a 500 problem each)
            log.exception("batched forward of %d frames failed", len(batch))
            for waiting in batch:
                if not waiting.future.done():
                    waiting.future.set_exception(exc)
            return
        finally:
            self.busy = False
        self._last_forward_s = time.perf_counter() - start
        if self.metrics is not None:
            self.metrics.batch_size.labels(self.metrics.service).observe(len(batch))
            self.metrics.forward_time.labels(self.metrics.service).observe(self._last_forward_s)
        for waiting, p_yes in zip(batch, answers, strict=True):
            if not waiting.future.done():
                waiting.future.set_result(p_yes)


PROBE_QUESTIONS = (
    "Question: Is the robot holding the red block? Answer:",
    "Question: Is the red block on the blue block? Answer:",
    "Question: Is the blue block on the green block? Answer:",
)
"""What a stacking monitor asks of a frame (three constraints), for the throughput probe."""


def measure_frames_per_s(backend: DetectorBackend, batch: int, *, size: int = 224, repeats: int = 3) -> float:
    """Frames per second of the backend's batched forward at ``batch`` frames of ``size`` px with three
    questions each (the best of ``repeats`` after a warm-up): what ``/readyz`` reports as
    ``frames_per_s``, from which the orchestrator sizes its realtime admission."""
    views = len(backend.camera.split("+")) if backend.camera else 1
    rng = np.random.default_rng(0)
    frames = [(rng.integers(0, 256, (size, size * views, 3), dtype=np.uint8), PROBE_QUESTIONS) for _ in range(batch)]
    backend.answer_frames(frames)
    best = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        backend.answer_frames(frames)
        best = min(best, time.perf_counter() - start)
    return batch / best
