"""The ``symbolic`` planner backend: a deterministic planner, no model (the default on a CPU).

- ``backend.py``: ``SymbolicPlanner``, the backend the registry names ``symbolic``;
- ``belief.py``: the belief state, replayed from the history the language models read (D.3);
- ``decide.py``: the next skill towards the task's goal and the constraints written with it
  (5.1, 5.2.1, D, Table 10).

What the other backends share with it (the task families, skills, constraint sets, grounding)
stays at the planner's top level.
"""

from services.planner.backends.symbolic.backend import SymbolicPlanner

__all__ = ["SymbolicPlanner"]
