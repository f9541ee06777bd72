"""``symbolic``: the deterministic reference planner (no model), the default on a CPU."""

import time

from language.goals import GoalError, parse_goal
from schemas.planner import PlanRequest, PlanResponse
from services.common.errors import ServiceError
from services.planner.backends.base import PlannerBackend
from services.planner.backends.symbolic.belief import replay
from services.planner.backends.symbolic.decide import NoAdmissibleSkill, decide
from services.planner.config import PlannerSettings
from services.planner.grounding import ground_constraints
from services.planner.responses import plan_response


class SymbolicPlanner(PlannerBackend):
    name = "symbolic"
    model_id = "symbolic-planner"

    def __init__(self, settings: PlannerSettings) -> None:
        self.settings = settings

    async def plan(self, request: PlanRequest) -> PlanResponse:
        start = time.perf_counter()
        try:
            task = parse_goal(request.instruction)
        except GoalError as exc:
            raise ServiceError.bad_field("instruction", exc.reason) from exc
        try:
            decision = decide(task, replay(request.history), request.admissible_skills)
        except NoAdmissibleSkill as exc:
            raise ServiceError.bad_field("admissible_skills", str(exc)) from exc
        constraints = ground_constraints(decision.constraints, request.admissible_constraints)
        return plan_response(
            request,
            decision.step,
            constraints,
            backend=self.name,
            model=self.model_id,
            started=start,
            include_prompt=self.settings.include_prompt,
        )
