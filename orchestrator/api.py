"""Orchestrator routes: thin, reaching the task manager through app state."""

import asyncio

from fastapi import APIRouter, Depends, Header, Query, Request, Response
from fastapi.responses import FileResponse, StreamingResponse

from orchestrator.events import sse_format
from orchestrator.films import task_video_path
from orchestrator.manager import QueueFull, TaskFinished, TaskManager, TaskNotFound
from schemas.orchestrator import TaskAccepted, TaskCreate, TaskList, TaskRecord, TaskStatus
from services.common.app import require_ready
from services.common.errors import ServiceError

router = APIRouter(prefix="/v1", dependencies=[Depends(require_ready)])

KEEPALIVE_S = 15.0
MAX_SEQ = 2**63 - 1  # the largest SQLite integer: an offset beyond it cannot be compared in SQL


def _manager(request: Request) -> TaskManager:
    return request.app.state.manager


async def _record(manager: TaskManager, task_id: str) -> TaskRecord:
    try:
        return await manager.get(task_id)
    except TaskNotFound:
        raise ServiceError(404, "Task not found", f"no task {task_id!r}") from None


@router.post("/tasks", status_code=202, response_model=TaskAccepted)
async def create_task(body: TaskCreate, request: Request, response: Response) -> TaskAccepted:
    try:
        record = await _manager(request).submit(body)
    except QueueFull as exc:
        raise ServiceError(429, "Too many queued tasks", str(exc)) from None
    links = {"self": f"/v1/tasks/{record.id}", "events": f"/v1/tasks/{record.id}/events"}
    response.headers["Location"] = links["self"]
    return TaskAccepted(id=record.id, status=record.status, links=links)


@router.get("/tasks", response_model=TaskList)
async def list_tasks(
    request: Request, status: TaskStatus | None = None, limit: int = Query(default=100, ge=1, le=1000)
) -> TaskList:
    return TaskList(tasks=await _manager(request).list(status, limit))


@router.get("/tasks/{task_id}", response_model=TaskRecord)
async def get_task(task_id: str, request: Request) -> TaskRecord:
    return await _record(_manager(request), task_id)


@router.delete("/tasks/{task_id}", response_model=TaskRecord)
async def cancel_task(task_id: str, request: Request) -> TaskRecord:
    manager = _manager(request)
    await _record(manager, task_id)
    try:
        return await manager.cancel(task_id)
    except TaskFinished as exc:
        raise ServiceError(409, "Task already ended", str(exc), extensions={"status": exc.record.status}) from None


@router.get("/tasks/{task_id}/events")
async def task_events(
    task_id: str,
    request: Request,
    after: int = Query(default=-1, ge=-1, le=MAX_SEQ, description="Replay events after this seq (-1: from the start)."),
    last_event_id: str | None = Header(default=None),
) -> StreamingResponse:
    manager = _manager(request)
    await _record(manager, task_id)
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

    return StreamingResponse(
        stream(), media_type="text/event-stream", headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"}
    )


@router.get("/tasks/{task_id}/video", response_class=FileResponse, responses={200: {"content": {"video/mp4": {}}}})
async def task_video(task_id: str, request: Request) -> FileResponse:
    """The episode's film (MP4): detector frames bordered green/red, captioned (Figures 11-12)."""
    record = await _record(_manager(request), task_id)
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
