"""The wire contract: pydantic v2 models that every service and the orchestrator import.

One module per service surface (``sim``, ``planner``, ``detector``, ``orchestrator``), plus
``tasks`` (the task spec and its disturbances, shared by the sim and the orchestrator),
``problem`` (RFC 9457 errors) and ``base`` (the strict base model).
"""

from schemas.base import WireModel
from schemas.problem import FieldError, Problem

__all__ = ["FieldError", "Problem", "WireModel"]
