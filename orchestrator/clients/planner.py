"""Planner client over HTTP (``protocols.PlannerClient``): planning is a pure function of its
request, so every call is safe to retry (after a refused or dropped connection, or a 503).

How long a plan may take depends on the backend (milliseconds for ``symbolic``, tens of seconds
for ``hf`` on a CPU): without a timeout of its own (``ORCH_PLANNER_TIMEOUT_S`` unset) the client
asks the planner once, from its ``/readyz`` ``plan_timeout_s``."""

from orchestrator.clients.base import RetryPolicy, ServiceCallError, ServiceClient
from schemas.planner import FullPlanRequest, FullPlanResponse, GroundRequest, GroundResponse, PlanRequest, PlanResponse

FALLBACK_PLAN_TIMEOUT_S = 60.0
"""The timeout of one plan when neither the settings nor the planner's /readyz give one."""


class HttpPlannerClient(ServiceClient):
    service = "planner"

    def __init__(self, http, *, timeout_s: float | None, retry: RetryPolicy) -> None:
        super().__init__(http, timeout_s=timeout_s or FALLBACK_PLAN_TIMEOUT_S, retry=retry)
        self._timeout_known = timeout_s is not None

    async def plan_timeout_s(self) -> float:
        """The timeout of one plan: the configured one, else the planner's own (asked once)."""
        if not self._timeout_known:
            try:
                response = await self.request("GET", "/readyz", operation="readyz", safe=True, timeout_s=10.0)
                advised = response.json().get("plan_timeout_s")
            except (ServiceCallError, ValueError, AttributeError):
                advised = None  # not ready yet: ask again on the next plan
            else:
                self._timeout_known = True
            if isinstance(advised, int | float) and advised > 0:
                self.timeout_s = float(advised)
        return self.timeout_s

    async def plan(self, request: PlanRequest) -> PlanResponse:
        response = await self.request(
            "POST",
            "/v1/plan",
            operation="plan",
            safe=True,
            timeout_s=await self.plan_timeout_s(),
            json=request.model_dump(mode="json"),
        )
        return PlanResponse.model_validate(response.json())

    async def plan_full(self, request: FullPlanRequest) -> FullPlanResponse:
        # an open-loop plan is up to max_steps plans in one call
        response = await self.request(
            "POST",
            "/v1/plan/full",
            operation="plan_full",
            safe=True,
            timeout_s=await self.plan_timeout_s() * request.max_steps,
            json=request.model_dump(mode="json"),
        )
        return FullPlanResponse.model_validate(response.json())

    async def ground(self, request: GroundRequest) -> GroundResponse:
        """The goal an instruction states in a scene (``POST /v1/ground``); a 422 ``ServiceCallError``
        names the reason (``field_reason("instruction")``) when it states none."""
        response = await self.request(
            "POST",
            "/v1/ground",
            operation="ground",
            safe=True,
            timeout_s=await self.plan_timeout_s(),
            json=request.model_dump(mode="json"),
        )
        return GroundResponse.model_validate(response.json())
