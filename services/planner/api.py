"""Planner routes: thin, reaching the backend through app state.

A backend that asks another server (``openai``) answers 502 when that server fails or its reply
cannot be used, and 504 when it gives no answer in time.
"""

from fastapi import Request

from language.goals import GoalError
from schemas.planner import FullPlanRequest, FullPlanResponse, GroundRequest, GroundResponse, PlanRequest, PlanResponse
from services.common.errors import ServiceError
from services.common.routes import problems, service_router
from services.planner.goal_grounding import checked

router = service_router()

UPSTREAM = {502: "Upstream LLM error", 504: "Upstream LLM timed out"}


@router.post("/plan", response_model=PlanResponse, responses=problems(UPSTREAM, "/v1/plan"))
async def plan(body: PlanRequest, request: Request) -> PlanResponse:
    """The next step of the task and the constraints to monitor while it runs (paper 4.1, 4.2)."""
    return await request.app.state.backend.plan(body)


@router.post("/plan/full", response_model=FullPlanResponse, responses=problems(UPSTREAM, "/v1/plan/full"))
async def plan_full(body: FullPlanRequest, request: Request) -> FullPlanResponse:
    """An open-loop plan of the whole task, each step planned as if the previous ones succeeded (SayCan)."""
    return await request.app.state.backend.plan_full(body)


@router.post(
    "/ground",
    response_model=GroundResponse,
    responses=problems({422: "Instruction not grounded", **UPSTREAM}, "/v1/ground"),
)
async def ground(body: GroundRequest, request: Request) -> GroundResponse:
    """The goal a free-form instruction states in a scene (its objects and places), in the canonical
    wording the sim and the planner read; 422 naming `instruction` with the reason when it states none
    (an object the scene lacks, an ambiguous order, another task). Asked before an episode starts."""
    try:
        return checked(body, await request.app.state.backend.ground(body))
    except GoalError as exc:
        raise ServiceError.bad_field("instruction", exc.reason, title="Instruction not grounded") from None
