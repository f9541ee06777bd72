"""RFC 9457 problem details, the error body of every service."""

from typing import Any

from pydantic import Field

from schemas.base import WireModel

PROBLEM_MEDIA_TYPE = "application/problem+json"


class FieldError(WireModel):
    """One invalid field of a request: where it is and why it was refused."""

    field: str = Field(description="Dotted path of the field, e.g. 'disturbances.drop_p' or 'body'.")
    reason: str = Field(description="Human-readable reason, e.g. 'Input should be less than or equal to 1'.")
    type: str | None = Field(default=None, description="Machine-readable error type, e.g. 'less_than_equal'.")


class Problem(WireModel):
    """``application/problem+json`` body (RFC 9457)."""

    type: str = Field(default="about:blank", description="URI reference identifying the problem type.")
    title: str = Field(description="Short summary of the problem type.")
    status: int = Field(ge=400, le=599, description="HTTP status code.")
    detail: str | None = Field(default=None, description="Explanation specific to this occurrence.")
    instance: str | None = Field(default=None, description="The request path that caused it.")
    errors: list[FieldError] = Field(default_factory=list, description="Per-field errors, for 4xx validation problems.")
    extensions: dict[str, Any] = Field(default_factory=dict, description="Problem-type specific members.")
