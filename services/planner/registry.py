"""Planner backends by name; each is imported only when chosen."""

from services.common.registry import BackendRegistry

REGISTRY = BackendRegistry(
    "planner",
    {
        "symbolic": "services.planner.backends.symbolic:SymbolicPlanner",
        "hf": "services.planner.backends.hf:HFPlanner",
        "openai": "services.planner.backends.openai:OpenAIPlanner",
    },
)
