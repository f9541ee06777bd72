"""Assembling a PlanResponse: the step, the constraint set and its +/- against the active set."""

import time

from language.goals import GoalError, parse_goal, to_wire
from schemas.planner import CandidateScore, GroundedGoal, PlanRequest, PlanResponse
from services.planner.constraint_sets import corrected_constraints, diff
from services.planner.prompt import DONE, build_prompt


def plan_response(
    request: PlanRequest,
    step: str,
    constraints: list[str],
    *,
    backend: str,
    model: str,
    started: float,
    scores: list[CandidateScore] | None = None,
    prompt: str | None = None,
    include_prompt: bool = False,
) -> PlanResponse:
    """``constraints`` is the set written with ``step`` (monitored while the step after it runs)."""
    done = step == DONE
    active = corrected_constraints(request.instruction, request.history)
    constraints = [] if done else constraints
    added, removed = diff(active, constraints)
    if include_prompt and prompt is None:
        prompt = build_prompt(request.scene, request.instruction, request.history)
    return PlanResponse(
        step=step,
        done=done,
        constraints=constraints,
        added=added,
        removed=removed,
        active_constraints=active,
        scores=scores,
        prompt=prompt if include_prompt else None,
        goal=goal_of_instruction(request.instruction),
        backend=backend,
        model=model,
        latency_ms=(time.perf_counter() - started) * 1000,
    )


def goal_of_instruction(instruction: str) -> GroundedGoal | None:
    """The goal a canonical instruction states (shown with every plan); None for any other wording."""
    try:
        return to_wire(parse_goal(instruction))
    except GoalError:
        return None
