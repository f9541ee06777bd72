"""Constraint texts → the yes/no question asked of the VLM (paper 4.3, Table 10).

Parsing and rendering live in ``language`` so every service agrees on what a constraint
means; this module only maps a text that does not parse to a 422 naming ``constraints[i]``.
"""

from collections.abc import Sequence
from dataclasses import dataclass

from language import ConstraintParseError, Predicate, parse_constraint, question_for
from schemas.problem import FieldError
from services.common.errors import ServiceError


@dataclass(frozen=True)
class PosedQuestion:
    constraint: str
    predicate: Predicate
    question: str  # "Question: Is the robot holding the red block? Answer:"


def pose_questions(constraints: Sequence[str], *, max_constraints: int, max_chars: int) -> list[PosedQuestion]:
    if not constraints:
        raise ServiceError.bad_field("request.constraints", "at least one constraint is required")
    if len(constraints) > max_constraints:
        raise ServiceError.bad_field(
            "request.constraints", f"{len(constraints)} constraints exceeds max_constraints={max_constraints}"
        )
    posed, errors = [], []
    for i, text in enumerate(constraints):
        field = f"request.constraints[{i}]"
        if len(text) > max_chars:
            errors.append(
                FieldError(field=field, reason=f"{len(text)} characters exceeds max_constraint_chars={max_chars}")
            )
            continue
        try:
            predicate = parse_constraint(text)
        except ConstraintParseError as exc:
            errors.append(FieldError(field=field, reason=str(exc), type="constraint_parse"))
            continue
        posed.append(PosedQuestion(text, predicate, question_for(predicate.positive())))
    if errors:
        raise ServiceError(
            422,
            "Invalid constraint",
            "; ".join(f"{e.field}: {e.reason}" for e in errors),
            errors=errors,
            type_="https://doremi.dev/problems/constraint",
        )
    return posed
