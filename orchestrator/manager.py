"""Tasks: submission, a bounded number of episodes at once with a queue, cancellation, restart.

A task is stored before its 202 is sent. Episodes run as asyncio tasks; at most
``max_concurrent_episodes`` of them hold a slot at once, the rest wait (queued). A stop of any
kind (SIGTERM, ``doremi down``, a crash) leaves queued tasks queued in the store. After a restart,
tasks that were running are marked ``interrupted`` (their events stay) and the sim sessions they
had opened are closed; queued ones run again.
"""

import asyncio
import logging
import uuid
from collections.abc import Callable

from orchestrator.admission import RealtimeAdmission
from orchestrator.clock import make_clock
from orchestrator.config import OrchestratorSettings
from orchestrator.engine import Episode, EpisodeServices
from orchestrator.events import EventBus
from orchestrator.films import EpisodeFilm, prune_videos, task_video_path
from orchestrator.frames import FrameRing, JudgedFrame
from orchestrator.grounding import ground_task, grounded_task
from orchestrator.policies import make_policy
from orchestrator.store import TaskStore, utcnow
from schemas.orchestrator import TaskCreate, TaskRecord

log = logging.getLogger("doremi.orchestrator.tasks")

TERMINAL = frozenset({"succeeded", "failed", "cancelled", "interrupted"})


def task_links(task_id: str, *, video: bool) -> dict[str, str]:
    """The URL paths of a task: itself, its event stream and, filmed, its video."""
    links = {"self": f"/v1/tasks/{task_id}", "events": f"/v1/tasks/{task_id}/events"}
    if video:
        links["video"] = f"/v1/tasks/{task_id}/video"
    return links


class TaskNotFound(KeyError):
    pass


class TaskFinished(Exception):
    def __init__(self, record: TaskRecord) -> None:
        super().__init__(f"task {record.id} already ended ({record.status})")
        self.record = record


class QueueFull(Exception):
    pass


class EpisodeMetrics:
    """Prometheus series of the episodes, on the service's registry (``/metrics``)."""

    def __init__(self, metrics) -> None:
        self.service = metrics.service
        self.episodes = metrics.counter(
            "doremi_episodes_total", "Episodes that ended, by policy and status.", ("policy", "status")
        )
        self.violations = metrics.counter("doremi_violations_total", "Constraint violations raised.", ("policy",))
        self.missed_ticks = metrics.counter(
            "doremi_detector_missed_ticks_total", "Detector ticks without an answer.", ("policy",)
        )
        self.abort_latency = metrics.histogram(
            "doremi_abort_latency_seconds",
            "Violation raised to skill aborted on the sim (wall time).",
            buckets=(0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 1.0),
        )
        self.detection_time = metrics.histogram(
            "doremi_detection_time_seconds",
            "Misalignment event to violation raised (sim time).",
            buckets=(0.1, 0.2, 0.3, 0.4, 0.6, 0.8, 1.0, 2.0, 5.0),
        )

    def observe(self, policy: str, status: str, result) -> None:
        self.episodes.labels(self.service, policy, status).inc()
        if result is None:
            return
        self.violations.labels(self.service, policy).inc(len(result.violations))
        self.missed_ticks.labels(self.service, policy).inc(result.missed_ticks)
        for latency in result.abort_latencies_s:
            self.abort_latency.labels(self.service).observe(latency)
        for detection in result.detection_times_s:
            self.detection_time.labels(self.service).observe(detection)


class HintRefused(Exception):
    """A task's backend hint this orchestrator cannot honour: ``field`` and why."""

    def __init__(self, field: str, reason: str, *, checkable: bool = True) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason
        self.checkable = checkable


class TaskManager:
    def __init__(
        self,
        settings: OrchestratorSettings,
        store: TaskStore,
        bus: EventBus,
        services: Callable[[TaskCreate], EpisodeServices],
        metrics: EpisodeMetrics | None = None,
    ) -> None:
        self.settings = settings
        self.metrics = metrics
        self.store = store
        self.bus = bus
        self.services = services
        self.slots = asyncio.Semaphore(settings.max_concurrent_episodes)
        self.admission = RealtimeAdmission(settings)  # realtime episodes within the detector's throughput
        self.running: dict[str, asyncio.Task] = {}
        self.records: dict[str, TaskRecord] = {}
        self.frames: dict[str, FrameRing] = {}  # of the running episodes; stored when each ends
        self._shutting_down = False  # cancelling what is left
        self._stopping = False  # no queued task starts any more

    async def recover(self) -> list[str]:
        """After a restart: running → interrupted (events kept, sim sessions closed); queued → run again."""
        interrupted, sessions = [], []
        for record in await self.store.tasks_with_status("running"):
            record = record.model_copy(
                update={
                    "status": "interrupted",
                    "ended_at": utcnow(),
                    "error": "the orchestrator stopped while the episode ran",
                }
            )
            await self.store.update_task(record)
            channel = self.bus.channel(record.id, await self.store.last_seq(record.id) + 1)
            channel.emit("task_interrupted", None, {"reason": record.error})
            await self.bus.writer.flush()
            self.bus.release(record.id)
            interrupted.append(record.id)
            sessions += [(record, sid) for sid in await self.store.session_ids(record.id)]
        await self._close_left_sessions(sessions)
        for record in await self.store.tasks_with_status("queued"):
            self.bus.channel(record.id, await self.store.last_seq(record.id) + 1)
            self._launch(record)
        if interrupted:
            log.warning("marked %d task(s) interrupted after a restart: %s", len(interrupted), ", ".join(interrupted))
        return interrupted

    async def _close_left_sessions(self, sessions: list[tuple[TaskRecord, str]]) -> None:
        """Close the sim sessions interrupted episodes left open, within one sim timeout; what cannot be
        closed now (the sim is down) the sim's lease reaps (``SIM_SESSION_LEASE_S``)."""

        async def close(record: TaskRecord, session_id: str) -> None:
            try:
                await self.services(record.request).sim.close_session(session_id)
            except Exception as exc:  # the sim's lease is the fallback; a restart must not fail on it
                log.warning("task %s: closing its sim session %s failed: %s", record.id, session_id, exc)

        if not sessions:
            return
        try:
            async with asyncio.timeout(self.settings.sim_timeout_s):
                await asyncio.gather(*(close(record, sid) for record, sid in sessions))
        except TimeoutError:
            log.warning("closing %d sim session(s) of interrupted tasks timed out", len(sessions))
        else:
            log.info("closed %d sim session(s) of interrupted tasks", len(sessions))

    async def check_hints(self, request: TaskCreate) -> None:
        """Honour a task's ``backends`` hints or refuse them (:class:`HintRefused`). Each service loads
        one backend (``PLANNER_BACKEND``, ``DETECTOR_BACKEND``) and cannot switch per request, so a
        hint is honoured when it names the backend the service runs, and refused otherwise."""
        hints = {"planner": request.backends.planner, "detector": request.backends.detector}
        if hints["detector"] and request.detector == "oracle":
            raise HintRefused("body.backends.detector", "a detector='oracle' episode asks no detector")
        services = None
        for name, wanted in hints.items():
            if not wanted:
                continue
            services = services or self.services(request)
            service = getattr(services, name)
            if service is None:
                raise HintRefused(f"body.backends.{name}", f"this orchestrator has no {name}")
            running = await service.backend()
            if running is None:
                raise HintRefused(f"body.backends.{name}", f"the {name} cannot say its backend now", checkable=False)
            if running != wanted:
                raise HintRefused(
                    f"body.backends.{name}",
                    f"the {name} runs the {running!r} backend and cannot switch per task; leave the hint out or "
                    f"ask for {running!r} (the backend is chosen when the {name} starts: {name.upper()}_BACKEND)",
                )

    async def check_detector_scene(self, request: TaskCreate) -> None:
        """Refuse (:class:`HintRefused` naming ``body.scene``) a task whose scene the detector's models were
        not trained on, as its /readyz says: the detector would refuse every frame and the episode end
        "detector unavailable". A detector that cannot say now is not a reason to refuse: the episode
        finds out."""
        if request.detector != "service":
            return
        detector = self.services(request).detector
        trained = await detector.trained_scenes() if detector is not None else None
        if trained is not None and trained.refuses(request.scene):
            raise HintRefused(
                "body.scene",
                f"the detector's models were trained on {' and '.join(trained.scenes)} frames only, not "
                f"{request.scene}: its frames would be refused (give it weights for {request.scene}, start it with "
                "DETECTOR_ALLOW_UNTRAINED_SCENE=true, or ask detector='oracle')",
            )

    async def submit(self, request: TaskCreate, client: str | None = None) -> TaskRecord:
        """Queue an episode on behalf of ``client`` (its token's name; None without tokens). Its
        instruction is grounded first (``orchestrator/grounding.py``): one that states no goal of the
        task raises ``InstructionRefused`` and nothing is queued."""
        if sum(1 for r in self.records.values() if r.status == "queued") >= self.settings.max_queued_tasks:
            raise QueueFull(f"{self.settings.max_queued_tasks} tasks are already queued (max_queued_tasks)")
        grounding = await ground_task(request, self.services(request).planner)
        record = TaskRecord(
            id=uuid.uuid4().hex,
            status="queued",
            created_at=utcnow(),
            request=request,
            grounding=grounding,
            client=client,
        )
        await self.store.insert_task(record)
        self.bus.channel(record.id).emit(
            "task_queued", None, {"policy": request.policy, "task": request.task, "seed": request.seed}
        )
        await self.bus.writer.flush()  # the 202 follows: a crash after it must not lose the first event
        self._launch(record)
        return record

    def _launch(self, record: TaskRecord) -> None:
        self.records[record.id] = record
        self.running[record.id] = asyncio.create_task(self._run(record), name=f"episode-{record.id}")

    async def get(self, task_id: str) -> TaskRecord:
        record = self.records.get(task_id) or await self.store.get_task(task_id)
        if record is None:
            raise TaskNotFound(task_id)
        return record

    async def list(self, status: str | None = None, limit: int = 100, client: str | None = None) -> list[TaskRecord]:
        """The newest tasks (of ``client`` only, unless None)."""
        stored = {r.id: r for r in await self.store.list_tasks(status, limit, client)}
        for record in self.records.values():  # the live view is fresher than the store
            if record.id in stored:
                stored[record.id] = record
        return list(stored.values())

    async def frame(self, task_id: str, index: int) -> JudgedFrame | None:
        """A frame the detector judged: from the live ring while the episode runs, else from the store."""
        ring = self.frames.get(task_id)
        if ring is not None:
            return ring.get(index)
        return await self.store.frame(task_id, index)

    async def cancel(self, task_id: str, wait_s: float = 10.0) -> TaskRecord:
        record = await self.get(task_id)
        task = self.running.get(task_id)
        if record.status in TERMINAL or task is None:
            raise TaskFinished(record)
        task.cancel()
        await asyncio.wait({task}, timeout=wait_s)
        return await self.get(task_id)

    async def _save(self, record: TaskRecord) -> TaskRecord:
        """Store ``record``, then show it: a status that ``GET /v1/tasks/{id}`` reports (it reads a
        live task from memory) is already in the store, so a client that sees "succeeded" never
        finds the store still saying "running"."""
        await self.store.update_task(record)
        self.records[record.id] = record
        return record

    def _noting_instruction(self, task_id: str, emit):
        """``emit``, keeping the instruction the sim generated (a task submitted without one) in the task."""

        def noting(kind: str, sim_time_s, data: dict) -> None:
            record = self.records.get(task_id)
            if kind == "session_opened" and record is not None and record.request.instruction is None:
                request = record.request.model_copy(update={"instruction": data.get("instruction")})
                self.records[task_id] = record.model_copy(update={"request": request})
            emit(kind, sim_time_s, data)

        return noting

    async def _run(self, record: TaskRecord) -> None:
        channel = self.bus.channel(record.id)
        episode: Episode | None = None
        film: EpisodeFilm | None = None
        requeued = False
        try:
            async with self.admission.slot(record.request, self._frames_per_s(record.request)), self.slots:
                if self._stopping:
                    requeued = True  # the service is stopping: it stays queued and runs after the restart
                    return
                record = await self._save(record.model_copy(update={"status": "running", "started_at": utcnow()}))
                channel.emit("task_started", None, {})
                request = grounded_task(record.request, record.grounding)
                services, emit = self.services(request), self._noting_instruction(record.id, channel.emit)
                ring = FrameRing(self.settings.frames_kept) if self.settings.frames_kept else None
                if ring is not None:
                    self.frames[record.id] = ring
                if request.record_video:
                    film = EpisodeFilm(services, request, self.settings)
                    services, emit = film.services, film.chain(emit)
                episode = Episode(
                    request,
                    services,
                    make_clock(request.clock, rate=self.settings.realtime_rate),
                    self.settings,
                    policy=make_policy(request),
                    emit=emit,
                    task_id=record.id,
                    frames=ring,
                )
                result = await episode.run()
                if film is not None:
                    written = await film.write(task_video_path(self.settings, record.id))
                    if written is not None:
                        await asyncio.to_thread(
                            prune_videos,
                            self.settings.video_dir,
                            max_files=self.settings.video_max_files,
                            max_mb=self.settings.video_max_mb,
                            keep=written,
                        )
                    channel.emit(
                        "video_written", None, {"url": task_links(record.id, video=True)["video"] if written else None}
                    )
                status = "succeeded" if result.success else "failed"
                record = await self._save(
                    self.records[record.id].model_copy(
                        update={
                            "status": status,
                            "ended_at": utcnow(),
                            "result": result,
                            "error": None if result.success else result.ended_reason,
                        }
                    )
                )
        except asyncio.CancelledError:
            if self._shutting_down and record.status == "queued":
                requeued = True  # it never started: stored as queued, it runs after the restart
                raise
            status = "interrupted" if self._shutting_down else "cancelled"
            reason = "the orchestrator shut down" if self._shutting_down else "cancelled by request"
            record = await asyncio.shield(
                self._save(
                    self.records.get(record.id, record).model_copy(
                        update={
                            "status": status,
                            "ended_at": utcnow(),
                            "result": episode.result() if episode and episode.session else None,
                            "error": reason,
                        }
                    )
                )
            )
            channel.emit(f"task_{status}", None, {"reason": reason})
            raise
        except Exception as exc:
            log.exception("task %s failed", record.id)
            record = await asyncio.shield(
                self._save(
                    self.records.get(record.id, record).model_copy(
                        update={
                            "status": "failed",
                            "ended_at": utcnow(),
                            "error": f"{type(exc).__name__}: {exc}",
                            "result": episode.result() if episode and episode.session else None,
                        }
                    )
                )
            )
        finally:
            if self.metrics is not None and record.status in TERMINAL:
                self.metrics.observe(record.request.policy, record.status, record.result)
            if not requeued:
                channel.emit("task_ended", None, {"status": record.status})
            await asyncio.shield(self._store_frames(record.id))
            await asyncio.shield(self.bus.writer.flush())
            self.bus.release(record.id)
            self.running.pop(record.id, None)
            self.records.pop(record.id, None)

    def _frames_per_s(self, request: TaskCreate):
        async def ask() -> float | None:
            detector = self.services(request).detector
            return await detector.frames_per_s() if detector is not None else None

        return ask

    async def _store_frames(self, task_id: str) -> None:
        ring = self.frames.get(task_id)
        try:
            if ring is not None and ring.frames:
                await self.store.append_frames(task_id, list(ring.frames))
        except Exception:
            log.exception("storing the judged frames of task %s failed", task_id)
        finally:
            self.frames.pop(task_id, None)

    async def shutdown(self, grace_s: float = 5.0) -> None:
        """uvicorn-style: wait out a grace period, then cancel what is left: running episodes are recorded
        interrupted, queued tasks stay queued in the store and run after the restart."""
        self._stopping = True
        if self.running:
            await asyncio.wait(set(self.running.values()), timeout=grace_s)
        self._shutting_down = True
        tasks = set(self.running.values())
        for task in tasks:
            task.cancel()
        if tasks:
            await asyncio.wait(tasks, timeout=grace_s)
