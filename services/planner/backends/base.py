"""The interface every planner backend implements (vLLM's engine-protocol shape)."""

import time
from abc import ABC, abstractmethod

from schemas.planner import (
    FullPlanRequest,
    FullPlanResponse,
    GroundRequest,
    GroundResponse,
    HistoryEntry,
    PlannedStep,
    PlanRequest,
    PlanResponse,
)
from services.planner.goal_grounding import ground_response, vocabulary_of
from services.planner.paraphrase import ground_by_rules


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

    async def ground(self, request: GroundRequest) -> GroundResponse:
        """The goal a free-form instruction states in the scene of ``request.objects`` and
        ``request.places`` (``POST /v1/ground``, before an episode; docs/design.md
        "Grounding an instruction"). Raises ``language.goals.GoalError`` with the reason when it
        states none.

        This default grounds with the paraphrase rules (``services/planner/paraphrase.py``),
        ``grounded_by="rules"``. A backend with a language model overrides it: it decodes, constrained
        to ``services.planner.candidates.candidate_instructions(vocabulary_of(request), ...)``, the
        canonical instruction it reads, and answers ``ground_response(..., grounded_by="model")``.
        The route checks every answer (``goal_grounding.checked``) whoever grounded it.
        """
        start = time.perf_counter()
        goal = ground_by_rules(request.instruction, vocabulary_of(request))
        return ground_response(
            request, goal, backend=self.name, model=self.model_id, started=start, grounded_by="rules"
        )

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
