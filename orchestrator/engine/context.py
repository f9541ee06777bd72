"""What one step sees of its episode (docs/design.md "One episode" and "Concurrency").

The step runner and the monitor work on a :class:`StepContext`, not on the episode: the sim
session, the observer, the recorder, the clock, the event sink, the few settings they need, and
the episode's own ways to read and move sim time. The episode builds it once its session is open.
"""

from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import Any

from language import ConstraintParseError, parse_constraint
from orchestrator.clients import SimSession
from orchestrator.clock import Clock
from orchestrator.engine.errors import ConstraintViolated
from orchestrator.engine.negation import negation_of
from orchestrator.engine.observe import Observer
from orchestrator.engine.recorder import EpisodeRecorder
from schemas.sim import SkillStatus

EventSink = Callable[[str, float | None, dict[str, Any]], None]
OwnEffect = Callable[[str, str | None], None]
"""Called with each 'grasped'/'released' sim event (kind, object) while a step runs."""


@dataclass(frozen=True)
class StepContext:
    session: SimSession
    observer: Observer
    recorder: EpisodeRecorder
    clock: Clock
    emit: EventSink
    sim_time: Callable[[], float]
    """The episode's current sim time (it moves with every ``advance``)."""
    advance: Callable[[float, OwnEffect | None], Awaitable[SkillStatus]]
    """Step the sim by dt; the episode records its events and moves its sim time."""
    idle: Callable[[float], Awaitable[None]]
    """Let sim time pass with no skill running (raises TimeLimitReached past the episode's limit)."""
    monitors: bool
    """Whether the policy runs its steps beside the constraint monitor (Algorithm 1 vs. the baselines)."""
    sim_step_s: float
    detector_period_s: float
    """Δt of Algorithm 1 (4.3), in sim seconds."""
    ensemble_k: int
    """Consecutive "no" answers that make a violation (B.4, C.1)."""
    max_consecutive_missed_ticks: int
    max_missed_tick_share: float
    """Missed ticks beyond this share of the episode's ticks end it failed (monitored blind otherwise)."""
    task_id: str

    def violation_raised(self, step_index: int, violation: ConstraintViolated, *, feedback_kind: str) -> float | None:
        """Time the detection and tell the world, before the abort goes out. ``feedback_kind`` is how
        the planner hears of it: ``violation`` mid-skill, ``detector`` after the step ended. A false
        alarm (the ground truth has the constraint holding) detects nothing: it has no detection time
        and leaves the pending misalignments to the violation that does detect them."""
        try:
            objects = parse_constraint(violation.constraint).args
        except ConstraintParseError:
            objects = ()
        false_alarm = violation.truth is True
        detection = None if false_alarm else self.recorder.violation_raised(violation.sim_time_s, objects)
        self.emit(
            "violation",
            violation.sim_time_s,
            {
                "step": step_index,
                "constraint": violation.constraint,
                "feedback": negation_of(violation.constraint),
                "feedback_kind": feedback_kind,
                "detection_time_s": detection,
                "ground_truth_satisfied": violation.truth,
            },
        )
        return detection
