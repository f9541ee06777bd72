"""The ``hf`` planner backend: a local transformers causal LM (paper 4.1, 4.2).

- ``backend.py``: ``HFPlanner``, the backend the registry names ``hf``;
- ``loading.py``: where the weights come from (hub id, local path, GGUF, SmolLM2 as packaged);
- ``scoring.py``: SayCan scoring of the admissible skills over one shared KV cache (4.1);
- ``constrained.py``: constrained decoding of the constraint list (4.2).

Only ``backend.py`` is imported with the package; torch and transformers load when a planner is
built.
"""

from services.planner.backends.hf.backend import HFPlanner

__all__ = ["HFPlanner"]
