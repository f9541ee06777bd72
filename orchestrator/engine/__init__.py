"""The episode engine: Algorithm 1 as structured concurrency over the three services."""

from orchestrator.engine.episode import Episode, EpisodeServices
from orchestrator.engine.errors import ConstraintViolated, DetectorUnavailable, TimeLimitReached

__all__ = ["ConstraintViolated", "DetectorUnavailable", "Episode", "EpisodeServices", "TimeLimitReached"]
