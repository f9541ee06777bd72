"""Sim routes: thin; physics runs off the event loop, frames on the render thread.

Errors: an unknown session is a 404 problem; an unknown skill, object, camera or constraint a
422 problem naming the field (the one skill that cannot start at all); a skill started while
one runs a 409 problem. A skill whose precondition fails runs open loop all the same (C.1); the
unmet precondition is a ``precondition_unmet`` event of the step's events (ground truth).
"""

import asyncio
from typing import Annotated

from fastapi import Path, Query, Request, Response

from schemas.sim import (
    VIEW_SEPARATOR,
    AbortResponse,
    CheckRequest,
    CheckResponse,
    FrameQuery,
    SessionCreate,
    SessionInfo,
    SessionList,
    SkillRequest,
    SkillStatus,
    StateResponse,
    StepRequest,
    StepResponse,
    missing_cameras,
)
from services.common.errors import ServiceError
from services.common.registry import UnknownBackendError
from services.common.routes import problems, service_router
from services.sim.errors import SceneError
from services.sim.metrics import SimMetrics
from services.sim.predicates import ConstraintCheckError
from services.sim.render import MEDIA_TYPES, FrameRenderer, SessionClosed
from services.sim.session import Session, SkillBusy
from services.sim.sessions import SessionManager, SessionNotFound, TooManySessions

router = service_router()

SessionId = Annotated[
    str, Path(description="The id `POST /v1/sessions` answered (`session_id`).", examples=["5dc0cc26e2650737"])
]
NOT_FOUND = problems({404: "Session not found"}, "/v1/sessions/5dc0cc26e2650737")
IMAGE = {"schema": {"type": "string", "contentMediaType": "image/jpeg"}}


def _manager(request: Request) -> SessionManager:
    return request.app.state.sessions


def _metrics(request: Request) -> SimMetrics:
    return request.app.state.sim_metrics


def _session(session_id: str, request: Request) -> Session:
    try:
        return _manager(request).get(session_id, request.state.client)
    except SessionNotFound:
        raise ServiceError(404, "Session not found", f"no session {session_id!r}") from None


def _scene_error(exc: SceneError, prefix: str = "body") -> ServiceError:
    return ServiceError.bad_field(f"{prefix}.{exc.field}", exc.reason)


async def reap_expired(app) -> list[str]:
    """Close the sessions whose lease ran out (``SIM_SESSION_LEASE_S``) and their renderers."""
    renderer: FrameRenderer = app.state.renderer
    expired = await asyncio.to_thread(app.state.sessions.reap_expired)
    for session_id in expired:
        await renderer.run(renderer.forget, session_id)
    if expired:
        app.state.sim_metrics.closed(len(expired))
    return expired


@router.post(
    "/sessions",
    status_code=201,
    response_model=SessionInfo,
    responses=problems({429: "Too many sessions"}, "/v1/sessions"),
)
async def create_session(body: SessionCreate, request: Request) -> SessionInfo:
    await reap_expired(request.app)
    try:
        session = await asyncio.to_thread(_manager(request).create, body, request.state.client)
    except TooManySessions as exc:
        raise ServiceError(429, "Too many sessions", str(exc)) from None
    except UnknownBackendError as exc:
        raise ServiceError.bad_field("body.scene", str(exc)) from None
    except SceneError as exc:
        raise _scene_error(exc) from None
    _metrics(request).opened()
    return await asyncio.to_thread(session.info)


@router.get("/sessions", response_model=SessionList)
async def list_sessions(request: Request) -> SessionList:
    return SessionList(sessions=_manager(request).ids(request.state.client))


@router.get("/sessions/{session_id}", response_model=SessionInfo, responses=NOT_FOUND)
async def get_session(session_id: SessionId, request: Request) -> SessionInfo:
    return await asyncio.to_thread(_session(session_id, request).info)


@router.post(
    "/sessions/{session_id}/skill",
    response_model=SkillStatus,
    responses=problems({404: "Session not found", 409: "A skill is running"}, "/v1/sessions/5dc0cc26e2650737/skill"),
)
async def start_skill(session_id: SessionId, body: SkillRequest, request: Request) -> SkillStatus:
    session = _session(session_id, request)
    try:
        return await asyncio.to_thread(session.start_skill, body.skill)
    except SkillBusy as exc:
        raise ServiceError(409, "A skill is running", str(exc)) from None
    except SceneError as exc:
        raise ServiceError.bad_field("body.skill", f"{body.skill!r}: {exc.reason}") from None


@router.post("/sessions/{session_id}/abort", response_model=AbortResponse, responses=NOT_FOUND)
async def abort_skill(session_id: SessionId, request: Request) -> AbortResponse:
    return await asyncio.to_thread(_session(session_id, request).abort)


@router.post("/sessions/{session_id}/step", response_model=StepResponse, responses=NOT_FOUND)
async def step(session_id: SessionId, body: StepRequest, request: Request) -> StepResponse:
    session = _session(session_id, request)
    before = session.sim_time
    response = await asyncio.to_thread(session.step, body.dt_s)
    _metrics(request).stepped(response.sim_time_s - before, response.events)
    return response


@router.get(
    "/sessions/{session_id}/frame",
    response_class=Response,
    responses={
        200: {
            "description": "The frame, JPEG or PNG (`format`); header X-Sim-Time-S: the sim time it shows.",
            "content": {
                "image/jpeg": IMAGE,
                "image/png": {"schema": {"type": "string", "contentMediaType": "image/png"}},
            },
        },
        **NOT_FOUND,
    },
)
async def frame(session_id: SessionId, query: Annotated[FrameQuery, Query()], request: Request) -> Response:
    session = _session(session_id, request)
    unknown = missing_cameras(query.camera, session.scene.cameras)
    if unknown:
        raise ServiceError.bad_field(
            "query.camera",
            f"unknown camera {unknown[0]!r}; cameras: {', '.join(session.scene.cameras)}"
            f" (join several with '{VIEW_SEPARATOR}' for side-by-side views)",
        )
    settings = request.app.state.settings
    updates = {}
    if "width" not in query.model_fields_set:
        updates["width"] = settings.frame_width
    if "height" not in query.model_fields_set:
        updates["height"] = settings.frame_height
    if updates:
        query = query.model_copy(update=updates)
    renderer: FrameRenderer = request.app.state.renderer
    try:
        image, sim_time = await renderer.run(renderer.frame, session, query)
    except SessionClosed:
        raise ServiceError(404, "Session not found", f"session {session_id!r} was closed") from None
    return Response(content=image, media_type=MEDIA_TYPES[query.format], headers={"X-Sim-Time-S": f"{sim_time:.6f}"})


@router.get("/sessions/{session_id}/state", response_model=StateResponse, responses=NOT_FOUND)
async def state(session_id: SessionId, request: Request) -> StateResponse:
    return await asyncio.to_thread(_session(session_id, request).state)


@router.post("/sessions/{session_id}/check", response_model=CheckResponse, responses=NOT_FOUND)
async def check(session_id: SessionId, body: CheckRequest, request: Request) -> CheckResponse:
    session = _session(session_id, request)
    try:
        return await asyncio.to_thread(session.check, body.constraints)
    except ConstraintCheckError as exc:
        raise ServiceError.bad_field(f"body.constraints.{exc.index}", f"{exc.text!r}: {exc.reason}") from None


@router.delete(
    "/sessions/{session_id}",
    status_code=204,
    response_class=Response,
    responses={204: {"description": "Closed."}, **NOT_FOUND},
)
async def close_session(session_id: SessionId, request: Request) -> Response:
    try:
        await asyncio.to_thread(_manager(request).remove, session_id, request.state.client)
    except SessionNotFound:
        raise ServiceError(404, "Session not found", f"no session {session_id!r}") from None
    _metrics(request).closed()
    renderer: FrameRenderer = request.app.state.renderer
    await renderer.run(renderer.forget, session_id)
    return Response(status_code=204)
