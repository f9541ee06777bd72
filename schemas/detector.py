"""Detector service contract (paper 4.3, C.3).

``POST /v1/detect`` and ``POST /v1/describe`` take ``multipart/form-data`` with a ``frame`` part
(JPEG or PNG bytes) and a ``request`` part holding the JSON of the request model below.
"""

from typing import Literal

from pydantic import ConfigDict, Field

from schemas.base import ModelWork, WireModel

MAX_CONSTRAINTS_PER_FRAME = 32


class DetectRequest(WireModel):
    """The ``request`` part of ``POST /v1/detect`` (JSON): the constraints to judge on the frame."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "constraints": ["The robot is holding red block", "The blue block is on the table"],
                    "scene": "tabletop",
                }
            ]
        }
    )

    constraints: list[str] = Field(
        min_length=1, max_length=MAX_CONSTRAINTS_PER_FRAME, description="Constraint texts, one question each."
    )
    scene: Literal["tabletop", "room"] | None = Field(
        default=None,
        description="Optional: the scene the frame is of. Backends that specialise use it (the compact model warns "
        "when its weights were trained on another scene's frames).",
    )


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
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "backend": "compact",
                    "model": "doremi-compact-tabletop-v3",
                    "latency_ms": 4.1,
                    "answers": [
                        {
                            "constraint": "The robot is holding red block",
                            "question": "Question: Is the robot holding red block? Answer:",
                            "p_yes": 0.97,
                            "answer": "yes",
                            "negated": False,
                            "satisfied": True,
                        }
                    ],
                    "violation_confidence": 0.87,
                    "warnings": [],
                }
            ]
        }
    )

    answers: list[ConstraintAnswer]
    violation_confidence: float = Field(
        default=0.5,
        gt=0.0,
        lt=1.0,
        description="The operating point: a constraint was reported violated when P(violated) >= this.",
    )
    warnings: list[str] = WARNINGS_FIELD


class DescribeRequest(WireModel):
    """The optional ``request`` part of ``POST /v1/describe`` (JSON)."""

    model_config = ConfigDict(
        json_schema_extra={"examples": [{"objects": ["red block", "blue block"], "scene": "tabletop"}]}
    )

    objects: list[str] = Field(default_factory=list, max_length=64, description="Scene objects to ask about (compact).")
    scene: Literal["tabletop", "room"] | None = Field(default=None, description="Optional: the scene of the frame.")


class DescribeResponse(ModelWork):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "backend": "compact",
                    "model": "doremi-compact-tabletop-v3",
                    "latency_ms": 6.0,
                    "description": "The robot is holding red block. The blue block is on the table.",
                    "warnings": [],
                }
            ]
        }
    )

    description: str
    warnings: list[str] = WARNINGS_FIELD
