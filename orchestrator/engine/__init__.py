"""The episode engine: Algorithm 1 as structured concurrency over the three services.

It runs the :class:`Policy` it is given and imports nothing of ``orchestrator.policies``.
"""

from orchestrator.engine.episode import Episode, EpisodeServices, Policy
from orchestrator.engine.errors import ConstraintViolated, DetectorUnavailable, TimeLimitReached

__all__ = ["ConstraintViolated", "DetectorUnavailable", "Episode", "EpisodeServices", "Policy", "TimeLimitReached"]
