"""The event log of each task: live subscribers and a single writer to SQLite; Server-Sent Events.

An event gets its sequence number and reaches the live subscribers synchronously when it is
emitted, and is queued for the one writer task that appends it to the store at once (batched
when several are waiting). A stream replays everything from the start (or after a given seq),
from memory while the task is live and from the store after it has ended, then follows live.
"""

import asyncio
import json
import logging
from collections.abc import AsyncIterator
from typing import Any

from orchestrator.store import TaskStore, utcnow
from schemas.orchestrator import EpisodeEvent

log = logging.getLogger("doremi.orchestrator.events")

_END = object()


class TaskChannel:
    """The events of one live task."""

    def __init__(self, task_id: str, writer: "EventWriter", first_seq: int = 0) -> None:
        self.task_id = task_id
        self.writer = writer
        self.next_seq = first_seq
        self.events: list[EpisodeEvent] = []
        self.subscribers: set[asyncio.Queue] = set()
        self.closed = False

    def emit(self, kind: str, sim_time_s: float | None, data: dict[str, Any] | None = None) -> EpisodeEvent:
        event = EpisodeEvent(
            seq=self.next_seq,
            task_id=self.task_id,
            kind=kind,
            sim_time_s=sim_time_s,
            wall_time=utcnow(),
            data=data or {},
        )
        self.next_seq += 1
        self.events.append(event)
        for queue in self.subscribers:
            queue.put_nowait(event)
        self.writer.put(event)
        return event

    def close(self) -> None:
        self.closed = True
        for queue in self.subscribers:
            queue.put_nowait(_END)

    async def follow(self, after_seq: int) -> AsyncIterator[EpisodeEvent]:
        # snapshot and subscribe in one synchronous step: nothing can fall between them
        backlog = [e for e in self.events if e.seq > after_seq]
        queue: asyncio.Queue = asyncio.Queue()
        if not self.closed:
            self.subscribers.add(queue)
        try:
            for event in backlog:
                yield event
            if self.closed:
                return
            while (item := await queue.get()) is not _END:
                if item.seq > after_seq:  # a client may resume from an id beyond the newest one
                    yield item
        finally:
            self.subscribers.discard(queue)


class EventWriter:
    """The single writer of events to the store."""

    def __init__(self, store: TaskStore) -> None:
        self.store = store
        self.queue: asyncio.Queue[EpisodeEvent] = asyncio.Queue()
        self.task: asyncio.Task | None = None

    def start(self) -> None:
        self.task = asyncio.create_task(self._run(), name="orchestrator-event-writer")

    def put(self, event: EpisodeEvent) -> None:
        self.queue.put_nowait(event)

    async def _run(self) -> None:
        while True:
            batch = [await self.queue.get()]
            while not self.queue.empty():
                batch.append(self.queue.get_nowait())
            try:
                await self.store.append_events(batch)
            except Exception:
                log.exception("writing %d events failed", len(batch))
            finally:
                for _ in batch:
                    self.queue.task_done()

    async def flush(self) -> None:
        await self.queue.join()

    async def stop(self) -> None:
        await self.flush()
        if self.task is not None:
            self.task.cancel()
            try:
                await self.task
            except asyncio.CancelledError:
                pass


class EventBus:
    def __init__(self, store: TaskStore) -> None:
        self.store = store
        self.writer = EventWriter(store)
        self.live: dict[str, TaskChannel] = {}

    def channel(self, task_id: str, first_seq: int = 0) -> TaskChannel:
        if task_id not in self.live:
            self.live[task_id] = TaskChannel(task_id, self.writer, first_seq)
        return self.live[task_id]

    def release(self, task_id: str) -> None:
        channel = self.live.pop(task_id, None)
        if channel is not None:
            channel.close()

    async def stream(self, task_id: str, after_seq: int = -1) -> AsyncIterator[EpisodeEvent]:
        channel = self.live.get(task_id)
        if channel is not None:
            async for event in channel.follow(after_seq):
                yield event
            return
        for event in await self.store.events(task_id, after_seq):
            yield event


def sse_format(event: EpisodeEvent) -> str:
    payload = event.model_dump(mode="json")
    return f"id: {event.seq}\nevent: {event.kind}\ndata: {json.dumps(payload)}\n\n"
