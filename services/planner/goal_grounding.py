"""Grounding an instruction in a scene's goal (``POST /v1/ground``; docs/design.md
"Grounding an instruction"): what every backend's answer passes before it is returned."""

import time

from language.goals import Goal, GoalError, check_grounding, from_wire, mentions, to_wire
from language.scenes import SceneVocabulary
from schemas.planner import GroundRequest, GroundResponse
from services.planner.candidates import candidate_instructions


def vocabulary_of(request: GroundRequest) -> SceneVocabulary:
    return SceneVocabulary(request.scene, tuple(request.objects), tuple(request.places))


def model_candidates(request: GroundRequest) -> list[str]:
    """The canonical instructions a language model grounds ``request`` into (``candidates.py``):
    the goals of the expected task (or every task of the scene) over the objects the instruction
    mentions, or over all the scene's when it mentions none. Raises ``GoalError`` when there are none."""
    vocabulary = vocabulary_of(request)
    named = [m.name for m in mentions(request.instruction, vocabulary) if m.known]
    families = [request.task] if request.task else None
    candidates = list(candidate_instructions(vocabulary, families=families, among=named or None))
    if not candidates:
        raise GoalError(f"the {request.scene} scene's objects allow no goal of {request.task or 'any task'}")
    return candidates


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
