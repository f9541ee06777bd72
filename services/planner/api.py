"""Planner routes: thin, reaching the backend through app state.

A backend that asks another server (``openai``) answers 502 when that server fails or its reply
cannot be used, and 504 when it gives no answer in time.
"""

from fastapi import Request

from schemas.planner import FullPlanRequest, FullPlanResponse, PlanRequest, PlanResponse
from services.common.routes import problems, service_router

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
