"""What the ``openai`` backend sends (``PLANNER_OPENAI_PROMPT``).

- ``d2``: the paper's D.2 prompt as chat messages: the header, the answer format and the
  admissible sets as the system message, the scene's few-shot examples and the task as the user's;
- ``short``: the fine-tuned planner's short prompt (``backends/hf/short_prompt.py``), for a server
  that serves that model (the base model with the LoRA adapter merged in): a plain text completion
  of exactly what the in-process planner reads, its answer one line ``<step> [<constraint>, ...]``.
"""

from schemas.planner import GroundRequest, PlanRequest
from services.planner.backends.hf.names import Names
from services.planner.backends.hf.short_prompt import grounding_prompt, prompt_text
from services.planner.prompt import few_shot, header, render_task

ANSWER_FORMAT = (
    "Answer with one line: the next step, written exactly as one of the admissible skills (or Done), "
    "then its constraints, e.g. 'Pick the red block, [Constraint: The robot is holding red block]'."
)
GOAL_FORMAT = "Answer with one line: the task the instruction asks for, written exactly as one of these tasks."
SHORT_STOP = ["\n"]
"""The short answer is one line; the fine-tuned model would go on with the next entry."""
SHORT_PLAN_STOP = ["\n", "]"]
"""A plan's answer ends with its constraint list: the fine-tuned model was trained on the answer
up to the list's ``]`` and nothing after it, so served freely it writes on past it."""


def plan_messages(request: PlanRequest) -> list[dict]:
    lines = [header(), ANSWER_FORMAT, "Admissible skills: " + "; ".join([*request.admissible_skills, "Done"])]
    if request.admissible_constraints:
        lines.append("Admissible constraints: " + "; ".join(request.admissible_constraints))
    return [
        {"role": "system", "content": "\n".join(lines)},
        {
            "role": "user",
            "content": f"{few_shot(request.scene)}\n\n{render_task(request.instruction, request.history)}",
        },
    ]


def correction(error: str) -> str:
    return f"That answer cannot be used: {error}. {ANSWER_FORMAT}"


def goal_messages(request: GroundRequest, candidates: list[str]) -> list[dict]:
    tasks = "\n".join(f"- {c}" for c in candidates)
    return [
        {"role": "system", "content": f"{header()}\n{GOAL_FORMAT}\nTasks:\n{tasks}"},
        {"role": "user", "content": f"Instruction: {' '.join(request.instruction.split())}"},
    ]


def short_plan_prompt(request: PlanRequest) -> str:
    """The short prompt of ``request`` as the caller hid its names (``hf/names.py``)."""
    return prompt_text(request)


def short_goal_prompt(request: GroundRequest, names: Names) -> str:
    return grounding_prompt(names.hide(request.instruction))
