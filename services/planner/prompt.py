"""The planning prompt in the paper's format (appendix D.2, D.3).

    <header>

    <few-shot examples of the scene's task families, one per paragraph>

    Task: <instruction>. (1) <step>, [Constraint: <c1>, <c2>], [Constraint violation: ...], (2)

Each executed step is rendered ``(n) <step>, [Constraint: ...]``, followed by its feedback
(``[Constraint violation: ...]``, ``[Detector: ...]``, ``[Success: ...]``, ``[Scene: ...]``), and
the prompt ends with ``(n+1)`` for the model to fill in. The few-shot examples live in data files
(``prompts/<scene>.txt``) so they can be edited without touching code. The examples follow the
paper's D.2 examples with their garbled parts written out correctly (duplicated step numbers and
run-together constraints in the stack example); like D.3's timeline they start at step (1).
"""

from functools import lru_cache
from importlib import resources

from schemas.planner import Feedback, HistoryEntry

FEEDBACK_LABELS = {
    "violation": "Constraint violation",
    "detector": "Detector",
    "success": "Success",
    "scene": "Scene",
}
DONE = "Done"


@lru_cache
def _prompt_file(name: str) -> str:
    return resources.files("services.planner").joinpath("prompts", name).read_text(encoding="utf-8").strip()


def header() -> str:
    return _prompt_file("header.txt")


def few_shot(scene: str) -> str:
    return _prompt_file(f"{scene}.txt")


def render_constraints(constraints: list[str]) -> str:
    return f"[Constraint: {', '.join(constraints)}]" if constraints else "[Constraint:]"


def render_feedback(feedback: Feedback) -> str:
    return f"[{FEEDBACK_LABELS[feedback.kind]}: {feedback.text}]"


def render_entry(number: int, entry: HistoryEntry) -> str:
    parts = [f"({number}) {entry.step}", render_constraints(entry.constraints)]
    parts += [render_feedback(f) for f in entry.feedback]
    return ", ".join(parts)


def render_task(instruction: str, history: list[HistoryEntry]) -> str:
    """``Task: ... (1) ..., (n) ..., (n+1)``: the part of the prompt that changes every step."""
    lines = [f"Task: {instruction.strip().rstrip('.')}."]
    lines += [render_entry(i, entry) + "," for i, entry in enumerate(history, start=1)]
    lines.append(f"({len(history) + 1})")
    return " ".join(lines)


def static_prefix(scene: str) -> str:
    """Header and few-shot examples: the same for every call of a scene (cached as KV by hf)."""
    return f"{header()}\n\n{few_shot(scene)}\n\n"


def build_prompt(scene: str, instruction: str, history: list[HistoryEntry]) -> str:
    return static_prefix(scene) + render_task(instruction, history)


def render_step_line(step: str, constraints: list[str]) -> str:
    """What a model writes after ``(n+1)``: ``<step>, [Constraint: ...]`` (or ``Done.``)."""
    return f"{DONE}." if step == DONE else f"{step}, {render_constraints(constraints)}"
