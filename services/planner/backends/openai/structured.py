"""Constrained output where the server offers it (``PLANNER_OPENAI_STRUCTURED``).

OpenAI's ``response_format`` of type ``json_schema`` names a JSON schema the reply must follow;
here its enums are the admissible skills (and ``Done``), the admissible constraint phrases and, when
grounding, the candidate canonical instructions, so a server that honours it can only answer a
usable plan. Who honours it (services/planner/README.md "The openai backend"): OpenAI's
structured-output models, vLLM (its structured-output engine reads ``response_format``) and the
llama.cpp server (it compiles the schema to a grammar). ``transformers serve``
accepts the field and ignores it with a warning: the reply is free text, which ``replies.py`` reads
as well. A server that refuses the field answers 400 or 422; under ``auto`` the backend then sends
the request again without it and keeps to free text (``backend.py``).
"""

from schemas.planner import PlanRequest
from services.planner.prompt import DONE


def plan_schema(request: PlanRequest) -> dict:
    """``{"step": <admissible skill or Done>, "constraints": [<admissible phrase>, ...]}``."""
    phrases = list(dict.fromkeys(request.admissible_constraints))
    items = {"type": "string", "enum": phrases} if phrases else {"type": "string"}
    return {
        "type": "object",
        "properties": {
            "step": {"type": "string", "enum": list(dict.fromkeys([*request.admissible_skills, DONE]))},
            "constraints": {"type": "array", "items": items},
        },
        "required": ["step", "constraints"],
        "additionalProperties": False,
    }


def goal_schema(candidates: list[str]) -> dict:
    """``{"instruction": <one of the candidate canonical instructions>}``."""
    return {
        "type": "object",
        "properties": {"instruction": {"type": "string", "enum": candidates}},
        "required": ["instruction"],
        "additionalProperties": False,
    }


def response_format(name: str, schema: dict) -> dict:
    """The request field, in OpenAI's shape (strict: every property required, no others)."""
    return {"type": "json_schema", "json_schema": {"name": name, "strict": True, "schema": schema}}
