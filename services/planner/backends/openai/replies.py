"""Parsing a chat model's free-text answer into a grounded step and constraint list (paper 4.1:
GPT-4 "directly outputs the next step"), validated against the scene's admissible sets."""

import re

from language import ConstraintParseError, parse_constraint, split_constraints
from services.planner.grounding import ground_constraints
from services.planner.prompt import DONE
from services.planner.skills import ground_step

_NUMBER = re.compile(r"^\s*\(\d+\)\s*")
_CONSTRAINT = re.compile(r"\[\s*constraints?\s*:(?P<body>[^\]]*)\]", re.IGNORECASE)


class ReplyError(ValueError):
    """A reply that names no admissible step or an inadmissible constraint; says which and why."""


def parse_reply(reply: str, admissible_skills: list[str], admissible_constraints: list[str]) -> tuple[str, list[str]]:
    """'(5) Pick the red block, [Constraint: The robot is holding red block]' → step, constraints."""
    lines = [line.strip() for line in reply.strip().splitlines() if line.strip()]
    if not lines:
        raise ReplyError("the reply is empty")
    line = _NUMBER.sub("", lines[0])
    match = _CONSTRAINT.search(line)
    step_text = (line[: match.start()] if match else line.split("[")[0]).strip().rstrip(",.").strip()
    step = ground_step(step_text, admissible_skills)
    if step is None:
        raise ReplyError(f"the step {step_text!r} is not one of the admissible skills")
    if step == DONE:
        return DONE, []
    texts = split_constraints(match.group("body")) if match else []
    for text in texts:
        try:
            parse_constraint(text)
        except ConstraintParseError as exc:
            raise ReplyError(str(exc)) from exc
    grounded = ground_constraints(texts, admissible_constraints)
    if admissible_constraints:
        allowed = set(admissible_constraints)
        outside = [t for t, g in zip(texts, grounded) if g not in allowed]
        if outside:
            raise ReplyError(f"the constraint {outside[0]!r} is not one of the admissible constraints")
    return step, grounded
