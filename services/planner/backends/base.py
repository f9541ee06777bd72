"""The interface every planner backend implements (vLLM's engine-protocol shape)."""

from abc import ABC, abstractmethod

from schemas.planner import FullPlanRequest, FullPlanResponse, PlanRequest, PlanResponse


class PlannerBackend(ABC):
    name: str
    model_id: str

    @abstractmethod
    async def plan(self, request: PlanRequest) -> PlanResponse:
        """The next step and its constraints."""

    async def plan_full(self, request: FullPlanRequest) -> FullPlanResponse:
        """An open-loop plan of the whole task (the SayCan baseline)."""
        raise NotImplementedError(f"backend {self.name!r} has no open-loop planning")

    async def check_health(self) -> None:
        """Raise if the backend cannot serve."""

    async def close(self) -> None:
        """Release what the backend holds."""
