"""Planner client over HTTP (``protocols.PlannerClient``): planning is a pure function of its
request, so every call is safe to retry."""

from orchestrator.clients.base import ServiceClient
from schemas.planner import FullPlanRequest, FullPlanResponse, PlanRequest, PlanResponse


class HttpPlannerClient(ServiceClient):
    service = "planner"

    async def plan(self, request: PlanRequest) -> PlanResponse:
        response = await self.request(
            "POST", "/v1/plan", operation="plan", safe=True, json=request.model_dump(mode="json")
        )
        return PlanResponse.model_validate(response.json())

    async def plan_full(self, request: FullPlanRequest) -> FullPlanResponse:
        response = await self.request(
            "POST", "/v1/plan/full", operation="plan_full", safe=True, json=request.model_dump(mode="json")
        )
        return FullPlanResponse.model_validate(response.json())
