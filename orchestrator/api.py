"""Orchestrator routes: thin, reaching the task manager through app state."""

import asyncio
from typing import Annotated

from fastapi import Header, Path, Query, Request, Response
from fastapi.responses import FileResponse, StreamingResponse

from orchestrator.clients import ServiceCallError
from orchestrator.events import sse_format
from orchestrator.films import task_video_path
from orchestrator.grounding import InstructionRefused
from orchestrator.manager import HintRefused, QueueFull, TaskFinished, TaskManager, TaskNotFound, task_links
from schemas.orchestrator import EXAMPLE_TASK_ID, TaskAccepted, TaskCreate, TaskList, TaskRecord, TaskStatus
from services.common.errors import ServiceError
from services.common.routes import problems, service_router

router = service_router()

KEEPALIVE_S = 15.0
MAX_SEQ = 2**63 - 1  # the largest SQLite integer: an offset beyond it cannot be compared in SQL

TaskId = Annotated[str, Path(description="The id `POST /v1/tasks` answered.", examples=[EXAMPLE_TASK_ID])]
TASK = f"/v1/tasks/{EXAMPLE_TASK_ID}"
NOT_FOUND = problems({404: "Task not found"}, TASK)
EVENTS_EXAMPLE = (
    f'id: 0\nevent: task_queued\ndata: {{"seq": 0, "task_id": "{EXAMPLE_TASK_ID}", "kind": "task_queued", '
    '"sim_time_s": null, "wall_time": "2026-12-17T11:00:00Z", "data": {"policy": "doremi", "task": "stack_in_order", '
    '"seed": 3}}\n\n'
)

SSE_EVENT = {
    "description": "One server-sent event (the stream is a sequence of them; ': keep-alive' comments carry none).",
    "type": "object",
    "required": ["id", "event", "data"],
    "properties": {
        "id": {"type": "string", "pattern": "^[0-9]+$", "description": "The event's seq."},
        "event": {"type": "string", "description": "The event's kind."},
        "data": {
            "type": "string",
            "contentMediaType": "application/json",
            "contentSchema": {"$ref": "#/components/schemas/EpisodeEvent"},
        },
    },
}


class EventStreamResponse(StreamingResponse):
    media_type = "text/event-stream"


def _manager(request: Request) -> TaskManager:
    return request.app.state.manager


async def _record(manager: TaskManager, task_id: str, request: Request) -> TaskRecord:
    """The task, if the calling client submitted it: another client's task is "not found" to it."""
    client = request.state.client
    try:
        record = await manager.get(task_id)
    except TaskNotFound:
        record = None
    if record is None or (client is not None and record.client != client):
        raise ServiceError(404, "Task not found", f"no task {task_id!r}")
    return record


@router.post(
    "/tasks",
    status_code=202,
    response_model=TaskAccepted,
    responses=problems(
        {422: "Instruction not grounded", 429: "Too many queued tasks", 503: "Planner unavailable"}, "/v1/tasks"
    ),
)
async def create_task(body: TaskCreate, request: Request, response: Response) -> TaskAccepted:
    """Queue an episode. A given instruction is grounded in the task's goal first (the planner's
    `POST /v1/ground`): one that states no goal of the task (an object the scene lacks, an ambiguous
    order, another task) is refused with 422 naming `instruction` and the reason, before any episode;
    so is a scene the detector's models were not trained on (422 naming `body.scene`)."""
    manager = _manager(request)
    try:
        await manager.check_hints(body)
        await manager.check_detector_scene(body)
    except HintRefused as exc:
        if not exc.checkable:
            raise ServiceError(503, "Service not ready", str(exc)) from None
        raise ServiceError.bad_field(exc.field, exc.reason) from None
    try:
        record = await manager.submit(body, request.state.client)
    except QueueFull as exc:
        raise ServiceError(429, "Too many queued tasks", str(exc)) from None
    except InstructionRefused as exc:
        raise ServiceError.bad_field("instruction", exc.reason, title="Instruction not grounded") from None
    except ServiceCallError as exc:
        raise ServiceError(503, "Planner unavailable", f"the instruction could not be grounded: {exc}") from None
    links = task_links(record.id, video=body.record_video)
    response.headers["Location"] = links["self"]
    return TaskAccepted(id=record.id, status=record.status, links=links)


@router.get("/tasks", response_model=TaskList)
async def list_tasks(
    request: Request, status: TaskStatus | None = None, limit: int = Query(default=100, ge=1, le=1000)
) -> TaskList:
    return TaskList(tasks=await _manager(request).list(status, limit, request.state.client))


@router.get("/tasks/{task_id}", response_model=TaskRecord, responses=NOT_FOUND)
async def get_task(task_id: TaskId, request: Request) -> TaskRecord:
    return await _record(_manager(request), task_id, request)


@router.delete(
    "/tasks/{task_id}",
    response_model=TaskRecord,
    responses=problems({404: "Task not found", 409: "Task already ended"}, TASK),
)
async def cancel_task(task_id: TaskId, request: Request) -> TaskRecord:
    manager = _manager(request)
    await _record(manager, task_id, request)
    try:
        return await manager.cancel(task_id)
    except TaskFinished as exc:
        raise ServiceError(409, "Task already ended", str(exc), extensions={"status": exc.record.status}) from None


@router.get(
    "/tasks/{task_id}/events",
    response_class=EventStreamResponse,
    responses={
        200: {
            "description": "Server-sent events: one per episode event (`id` its seq, `event` its kind, `data` the "
            "EpisodeEvent as JSON), ': keep-alive' comments, closed after `task_ended`.",
            "content": {"text/event-stream": {"schema": SSE_EVENT, "example": EVENTS_EXAMPLE}},
        },
        **problems({400: "Invalid request", 404: "Task not found"}, f"{TASK}/events"),
    },
)
async def task_events(
    task_id: TaskId,
    request: Request,
    after: int = Query(default=-1, ge=-1, le=MAX_SEQ, description="Replay events after this seq (-1: from the start)."),
    last_event_id: str | None = Header(default=None),
) -> StreamingResponse:
    manager = _manager(request)
    await _record(manager, task_id, request)
    if last_event_id is not None:
        try:
            seq = int(last_event_id)
        except ValueError:
            raise ServiceError.bad_field("Last-Event-ID", "must be an event seq (an integer)", status=400) from None
        if not -1 <= seq <= MAX_SEQ:
            raise ServiceError.bad_field("Last-Event-ID", f"must be an event seq in [-1, {MAX_SEQ}]", status=400)
        after = max(after, seq)

    async def stream():
        events = manager.bus.stream(task_id, after).__aiter__()
        pending = asyncio.ensure_future(anext(events))
        try:
            while True:
                done, _ = await asyncio.wait({pending}, timeout=KEEPALIVE_S)
                if not done:
                    yield ": keep-alive\n\n"  # an SSE comment: holds proxies and clients open
                    continue
                try:
                    event = pending.result()
                except StopAsyncIteration:
                    return
                yield sse_format(event)
                pending = asyncio.ensure_future(anext(events))
        finally:
            # the pending anext runs the generator: it must have finished before the generator is closed
            pending.cancel()
            await asyncio.gather(pending, return_exceptions=True)
            await events.aclose()

    return EventStreamResponse(stream(), headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


@router.get(
    "/tasks/{task_id}/frames/{frame}",
    response_class=Response,
    responses={
        200: {
            "description": "A frame the detector judged (JPEG, as the sim sent it); `X-Sim-Time-S` says when.",
            "content": {"image/jpeg": {"schema": {"type": "string", "contentMediaType": "image/jpeg"}}},
        },
        **problems({404: "Frame not kept"}, f"{TASK}/frames/0"),
    },
)
async def task_frame(
    task_id: TaskId,
    request: Request,
    frame: int = Path(ge=0, description="The frame a `detector_tick` event names (`data.frame`).", examples=[0]),
) -> Response:
    """A frame the detector judged, as the sim sent it; its ``detector_tick`` event names it (``data.frame``).
    The last ``frames_kept`` of each episode are kept (orchestrator/frames.py)."""
    manager = _manager(request)
    await _record(manager, task_id, request)
    judged = await manager.frame(task_id, frame)
    if judged is None:
        raise ServiceError(
            404,
            "Frame not kept",
            f"task {task_id!r} keeps no frame {frame} (only the last {request.app.state.settings.frames_kept} "
            "frames the detector judged in each episode, and none of a ground-truth episode)",
        )
    headers = {"Cache-Control": "private, max-age=86400, immutable"}
    if judged.sim_time_s is not None:
        headers["X-Sim-Time-S"] = f"{judged.sim_time_s:.6f}"
    return Response(judged.image, media_type=judged.media_type, headers=headers)


@router.get(
    "/tasks/{task_id}/video",
    response_class=FileResponse,
    responses={
        200: {
            "description": "The episode's film (MP4).",
            "content": {"video/mp4": {"schema": {"type": "string", "contentMediaType": "video/mp4"}}},
        },
        **problems({404: "No video", 409: "Video not ready"}, f"{TASK}/video"),
    },
)
async def task_video(task_id: TaskId, request: Request) -> FileResponse:
    """The episode's film (MP4): detector frames bordered green/red, captioned (Figures 11-12)."""
    record = await _record(_manager(request), task_id, request)
    if not record.request.record_video:
        raise ServiceError(404, "No video", f"task {task_id!r} was not submitted with record_video=true")
    path = task_video_path(request.app.state.settings, task_id)
    if path.exists():
        return FileResponse(path, media_type="video/mp4", filename=f"{task_id}.mp4")
    if record.status in ("queued", "running"):
        raise ServiceError(
            409, "Video not ready", f"task {task_id!r} is {record.status}; its video is written when the episode ends"
        )
    raise ServiceError(
        404,
        "No video",
        f"task {task_id!r} ended {record.status} without a video (no frame was taken, or the films' retention "
        "limit deleted it: video_max_files, video_max_mb)",
    )
