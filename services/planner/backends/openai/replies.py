"""Parsing a chat model's free-text answer into a grounded step and constraint list (paper 4.1:
GPT-4 "directly outputs the next step"), validated against the scene's admissible sets."""

import re

from language import ConstraintParseError, parse_constraint, split_constraints
from services.planner.grounding import ground_constraints
from services.planner.prompt import DONE
from services.planner.skills import ground_step

# What chat models put around the step: "(5) ", "1. ", "- ", "**...**", "Step: ", "Next step 5: ",
# quotes, a trailing period. Stripped in turn until none is left.
_DECORATION = re.compile(
    r"^\s*(?:\(\d+\)|\d+\s*[.):]|[-*\u2022>]\s|(?:the\s+)?(?:next\s+)?(?:step|answer|action|plan)(?:\s*\d+)?\s*[:\-\u2013]|"
    r"\*\*|__|`+|[\"'\u201c\u201d\u2018\u2019])\s*",
    re.IGNORECASE,
)
_TRAILING = re.compile(r"(?:\s*(?:\*\*|__|`+|[\"'\u201c\u201d\u2018\u2019.,;:!]))+\s*$")
_CONSTRAINT = re.compile(r"\[\s*constraints?\s*:(?P<body>[^\]]*)\]", re.IGNORECASE)


def clean_step(text: str) -> str:
    """'1. **Pick the blue block.**' → 'Pick the blue block' (numbering, labels, markup, quotes)."""
    while (stripped := _TRAILING.sub("", _DECORATION.sub("", text, count=1))) != text:
        text = stripped
    return text.strip()


class ReplyError(ValueError):
    """A reply that names no admissible step or an inadmissible constraint; says which and why."""


def parse_reply(reply: str, admissible_skills: list[str], admissible_constraints: list[str]) -> tuple[str, list[str]]:
    """'(5) Pick the red block, [Constraint: The robot is holding red block]' → step, constraints.

    The usual shapes of a chat reply are read too: a numbered or bulleted line ("1. Pick the blue
    block"), a label ("Step: ...", "Next step: ..."), quotes, markup and a trailing period; the
    first line that names an admissible step is the answer (a model may open with "Sure!")."""
    lines = [line.strip() for line in reply.strip().splitlines() if line.strip()]
    if not lines:
        raise ReplyError("the reply is empty")
    step, match, first_text = None, None, None
    for line in lines:
        match = _CONSTRAINT.search(line)
        step_text = clean_step(line[: match.start()] if match else line.split("[")[0])
        first_text = step_text if first_text is None else first_text
        if step_text and (step := ground_step(step_text, admissible_skills)) is not None:
            break
    if step is None:
        raise ReplyError(f"the step {first_text!r} is not one of the admissible skills")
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
