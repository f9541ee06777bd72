"""Grounding a task's instruction before its episode starts (docs/design.md "Grounding an instruction").

A task given in free form ("stack blue red green, please") is grounded by the planner
(``POST /v1/ground``) in the scene's vocabulary, checked again here with the shared parser
(whoever grounded it), and compared with the task's params. The episode then runs on the goal's
canonical instruction, which the sim and the planner both read. An instruction that states no goal
of the task is refused here, before any session opens: the REST API answers 422 naming
``instruction``, ``doremi run`` exits 2 with the reason; never a planner 422 mid-episode.
"""

from language.goals import Goal, GoalError, check_grounding, from_wire
from language.scenes import scene_vocabulary
from orchestrator.clients import PlannerClient, ServiceCallError
from schemas.orchestrator import Grounding, TaskCreate
from schemas.planner import GroundRequest


class InstructionRefused(ValueError):
    """The instruction states no goal of the task; ``reason`` says why (field 'instruction')."""

    def __init__(self, reason: str) -> None:
        super().__init__(f"instruction not grounded: {reason}")
        self.reason = reason


async def ground_task(task: TaskCreate, planner: PlannerClient) -> Grounding | None:
    """The goal ``task.instruction`` states (None when the task gives none: the sim writes it from
    the params); raises :class:`InstructionRefused`, or ``ServiceCallError`` when the planner fails."""
    if task.instruction is None:
        return None
    vocabulary = scene_vocabulary(task.scene)
    request = GroundRequest(
        instruction=task.instruction,
        scene=task.scene,
        task=task.task,
        objects=list(vocabulary.objects),
        places=list(vocabulary.places),
    )
    try:
        answer = await planner.ground(request)
    except ServiceCallError as exc:
        reason = exc.field_reason("instruction") if exc.status == 422 else None
        if reason is None:
            raise
        raise InstructionRefused(reason) from None
    goal = from_wire(answer.goal)
    try:
        canonical = check_grounding(task.instruction, goal, vocabulary, task.task)
    except GoalError as exc:
        raise InstructionRefused(exc.reason) from None
    _check_params(task, goal)
    return Grounding(instruction=canonical, goal=answer.goal, grounded_by=answer.grounded_by, backend=answer.backend)


def _check_params(task: TaskCreate, goal: Goal) -> None:
    """Params given beside the instruction must say the same (the sim would refuse the session)."""
    p = task.params
    named = {
        "params.blocks": [f"{c.strip().lower()} block" for c in p.blocks] if p.blocks else None,
        "params.block": [f"{p.block.strip().lower()} block"] if p.block else None,
        "params.box": [f"{p.box.strip().lower().removesuffix(' box')} box"] if p.box else None,
        "params.foods": [f.strip().lower() for f in p.foods] if p.foods else None,
    }
    for field, objects in named.items():
        if objects is not None and objects != list(goal.objects):
            raise InstructionRefused(
                f"the instruction names {', '.join(goal.objects)} but {field} says {', '.join(objects)}"
            )
    if (
        p.finish_distance_m is not None
        and goal.distance_m is not None
        and abs(p.finish_distance_m - goal.distance_m) > 1e-6
    ):
        raise InstructionRefused(
            f"the instruction says {goal.distance_m:g} m but params.finish_distance_m is {p.finish_distance_m:g}"
        )


def grounded_task(task: TaskCreate, grounding: Grounding | None) -> TaskCreate:
    """The task its episode runs: with the canonical instruction when it was grounded."""
    return task.model_copy(update={"instruction": grounding.instruction}) if grounding is not None else task
