"""Grounding an instruction in a scene's goal (``POST /v1/ground``; docs/design.md
"Grounding an instruction"): what every backend's answer passes before it is returned."""

import time

from language.goals import Goal, check_grounding, from_wire, to_wire
from language.scenes import SceneVocabulary
from schemas.planner import GroundRequest, GroundResponse


def vocabulary_of(request: GroundRequest) -> SceneVocabulary:
    return SceneVocabulary(request.scene, tuple(request.objects), tuple(request.places))


def ground_response(
    request: GroundRequest, goal: Goal, *, backend: str, model: str, started: float, grounded_by: str
) -> GroundResponse:
    """A backend's grounding of ``request`` as ``goal``, in its canonical wording."""
    return GroundResponse(
        goal=to_wire(goal),
        instruction=check_grounding(request.instruction, goal, vocabulary_of(request), request.task),
        grounded_by=grounded_by,
        backend=backend,
        model=model,
        latency_ms=(time.perf_counter() - started) * 1000,
    )


def checked(request: GroundRequest, response: GroundResponse) -> GroundResponse:
    """``response`` once its goal passed the shared checks (the expected family, a goal the scene
    can hold, a canonical instruction that reads back to it, nothing named that it leaves out);
    raises ``GoalError``. Whoever grounded it, a backend's answer is checked here."""
    canonical = check_grounding(request.instruction, from_wire(response.goal), vocabulary_of(request), request.task)
    return response.model_copy(update={"instruction": canonical})
