"""Detector service contract (paper 4.3, C.3).

``POST /v1/detect`` and ``POST /v1/describe`` take ``multipart/form-data`` with a ``frame`` part
(JPEG or PNG bytes) and a ``request`` part holding the JSON of the request model below.
"""

from typing import Literal

from pydantic import Field

from schemas.base import ModelWork, WireModel

MAX_CONSTRAINTS_PER_FRAME = 32


class DetectRequest(WireModel):
    constraints: list[str] = Field(min_length=1, max_length=MAX_CONSTRAINTS_PER_FRAME)
    scene: Literal["tabletop", "room"] | None = Field(default=None, description="Hint for backends that specialise.")


class ConstraintAnswer(WireModel):
    constraint: str
    question: str = Field(description="The prompt asked, e.g. 'Question: Is the robot holding the red block? Answer:'.")
    p_yes: float = Field(ge=0.0, le=1.0, description="P('yes') from the yes/no logits of the question.")
    answer: Literal["yes", "no"]
    negated: bool = Field(description="The constraint was negative ('The robot is not holding meat').")
    satisfied: bool = Field(
        description="The constraint holds: answer 'yes' for a positive constraint, 'no' for a negated one."
    )


WARNINGS_FIELD = Field(
    default_factory=list,
    description="Why these answers may not be trusted, e.g. a model trained on another scene's frames.",
)


class DetectResponse(ModelWork):
    answers: list[ConstraintAnswer]
    violation_confidence: float = Field(
        default=0.5,
        gt=0.0,
        lt=1.0,
        description="The operating point: a constraint was reported violated when P(violated) >= this.",
    )
    warnings: list[str] = WARNINGS_FIELD


class DescribeRequest(WireModel):
    objects: list[str] = Field(default_factory=list, max_length=64, description="Scene objects to ask about (compact).")
    scene: Literal["tabletop", "room"] | None = None


class DescribeResponse(ModelWork):
    description: str
    warnings: list[str] = WARNINGS_FIELD
