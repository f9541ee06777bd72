"""The interface every planner backend implements (vLLM's engine-protocol shape)."""

import time
from abc import ABC, abstractmethod

from schemas.planner import (
    FullPlanRequest,
    FullPlanResponse,
    HistoryEntry,
    PlannedStep,
    PlanRequest,
    PlanResponse,
)


class PlannerBackend(ABC):
    name: str
    model_id: str
    plan_timeout_s: float = 10.0
    """How long a client should wait for one plan before it gives up (shown on ``/readyz``): a
    backend whose plans are slow (a language model on a CPU) says so, so that an orchestrator
    without a timeout of its own fails no episode by waiting too little."""

    @abstractmethod
    async def plan(self, request: PlanRequest) -> PlanResponse:
        """The next step and its constraints."""

    async def plan_full(self, request: FullPlanRequest) -> FullPlanResponse:
        """An open-loop plan of the whole task (the SayCan baseline, paper 5.1).

        Each step is planned after the previous ones as if every step succeeded: no feedback
        enters the history, which is what makes SayCan open loop.
        """
        start = time.perf_counter()
        history: list[HistoryEntry] = []
        steps: list[PlannedStep] = []
        for _ in range(request.max_steps):
            answer = await self.plan(
                PlanRequest(
                    instruction=request.instruction,
                    scene=request.scene,
                    admissible_skills=request.admissible_skills,
                    admissible_constraints=request.admissible_constraints,
                    history=history,
                )
            )
            steps.append(PlannedStep(step=answer.step, constraints=answer.constraints))
            if answer.done:
                break
            history.append(HistoryEntry(step=answer.step, constraints=answer.constraints))
        return FullPlanResponse(
            steps=steps, backend=self.name, model=self.model_id, latency_ms=(time.perf_counter() - start) * 1000
        )

    async def check_health(self) -> dict:
        """Asked on every ``/readyz``: what to add to its answer; raise (with the reason) if the
        backend cannot serve now. A local model needs no check."""
        return {}

    async def close(self) -> None:
        """Release what the backend holds."""
