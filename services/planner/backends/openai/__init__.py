"""The ``openai`` planner backend: a chat model behind an OpenAI-compatible endpoint (paper 4.1).

- ``backend.py``: ``OpenAIPlanner``, the backend the registry names ``openai``;
- ``replies.py``: the model's free-text answer parsed into a step and constraints grounded in the
  scene's admissible sets.
"""

from services.planner.backends.openai.backend import OpenAIPlanner

__all__ = ["OpenAIPlanner"]
