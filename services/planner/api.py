"""Planner routes: thin, reaching the backend through app state."""

from fastapi import APIRouter, Depends, Request

from schemas.planner import FullPlanRequest, FullPlanResponse, PlanRequest, PlanResponse
from services.common.app import require_ready

router = APIRouter(prefix="/v1", dependencies=[Depends(require_ready)])


@router.post("/plan", response_model=PlanResponse)
async def plan(body: PlanRequest, request: Request) -> PlanResponse:
    return await request.app.state.backend.plan(body)


@router.post("/plan/full", response_model=FullPlanResponse)
async def plan_full(body: FullPlanRequest, request: Request) -> FullPlanResponse:
    return await request.app.state.backend.plan_full(body)
