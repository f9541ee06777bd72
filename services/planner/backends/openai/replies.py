"""Parsing a model's answer into a grounded step and constraint list (paper 4.1: GPT-4 "directly
outputs the next step"), validated against the scene's admissible sets. Three shapes are read:
the JSON object a structured request asks for (``structured.py``), the D.2 line
``Pick the red block, [Constraint: ...]`` in the usual dress of a chat reply, and the fine-tuned
planner's short answer ``Pick the red block [The robot is holding red block]``."""

import json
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
_SHORT_ANSWER = re.compile(r"^\s*(?P<step>[^\[\n]*?)\s*(?:\[(?P<body>[^\]]*)(?:\].*)?)?\s*$")
"""``<step>`` or ``<step> [<constraints>]``: what follows the list's closing bracket is not read
(a model served without a stop at the bracket writes on: "[...] o2 block] is on ..."), and a list
cut at the bracket by the ``]`` stop sequence (``prompts.SHORT_PLAN_STOP``) is whole."""


def clean_step(text: str) -> str:
    """'1. **Pick the blue block.**' → 'Pick the blue block' (numbering, labels, markup, quotes)."""
    while (stripped := _TRAILING.sub("", _DECORATION.sub("", text, count=1))) != text:
        text = stripped
    return text.strip()


class ReplyError(ValueError):
    """A reply that names no admissible step or an inadmissible constraint; says which and why."""


def _json_object(reply: str) -> dict | None:
    text = reply.strip()
    if not text.startswith("{"):
        return None
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


def parse_reply(reply: str, admissible_skills: list[str], admissible_constraints: list[str]) -> tuple[str, list[str]]:
    """'(5) Pick the red block, [Constraint: The robot is holding red block]' → step, constraints.

    A JSON object ``{"step": ..., "constraints": [...]}`` (a structured reply) is read as such.
    The usual shapes of a chat reply are read too: a numbered or bulleted line ("1. Pick the blue
    block"), a label ("Step: ...", "Next step: ..."), quotes, markup and a trailing period; the
    first line that names an admissible step is the answer (a model may open with "Sure!")."""
    if (answer := _json_object(reply)) is not None:
        return _parse_json(answer, admissible_skills, admissible_constraints)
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
    return step, _checked_constraints(split_constraints(match.group("body")) if match else [], admissible_constraints)


def _parse_json(answer: dict, admissible_skills: list[str], admissible_constraints: list[str]) -> tuple[str, list[str]]:
    text, texts = answer.get("step"), answer.get("constraints", [])
    if not isinstance(text, str) or (step := ground_step(text, admissible_skills)) is None:
        raise ReplyError(f"the step {text!r} is not one of the admissible skills")
    if not isinstance(texts, list) or not all(isinstance(t, str) for t in texts):
        raise ReplyError("the constraints are not a list of texts")
    return (DONE, []) if step == DONE else (step, _checked_constraints(texts, admissible_constraints))


def parse_short_answer(
    reply: str, admissible_skills: list[str], admissible_constraints: list[str]
) -> tuple[str, list[str]]:
    """The fine-tuned planner's answer (``backends/hf/short_prompt.py``): its first line,
    ``<step> [<constraint>, ...]``, the step written exactly as an admissible skill or ``Done``."""
    first = reply.strip().splitlines()[0] if reply.strip() else ""
    match = _SHORT_ANSWER.match(first)
    if not first or match is None:
        raise ReplyError(f"the reply {first!r} is not '<step> [<constraint>, ...]'")
    step = ground_step(match.group("step"), admissible_skills) if match.group("step") else None
    if step is None:
        raise ReplyError(f"the step {match.group('step')!r} is not one of the admissible skills")
    if step == DONE:
        return DONE, []
    return step, _checked_constraints(split_constraints(match.group("body") or ""), admissible_constraints)


def _checked_constraints(texts: list[str], admissible_constraints: list[str]) -> list[str]:
    """Each text parsed, grounded in the admissible phrases; one outside them is an error."""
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
    return grounded


def goal_text(reply: str) -> str:
    """The canonical instruction a grounding reply names: the JSON object's ``instruction``, else
    its first line without numbering, labels, quotes or markup (``language.goals.parse_goal`` then
    reads it, as it reads every grounding)."""
    if (answer := _json_object(reply)) is not None:
        text = answer.get("instruction")
        if not isinstance(text, str):
            raise ReplyError("the reply's JSON object has no text 'instruction'")
        return text.strip()
    lines = [line.strip() for line in reply.strip().splitlines() if line.strip()]
    if not lines:
        raise ReplyError("the reply is empty")
    return clean_step(lines[0])
