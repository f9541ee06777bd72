"""The exceptions that end a step or an episode."""

from dataclasses import dataclass, field


@dataclass
class ConstraintViolated(Exception):
    """Raised by the monitor: a constraint was answered unsatisfied on k consecutive ticks (B.4, C.1)."""

    constraint: str
    sim_time_s: float
    wall_time: float
    unsatisfied: list[str] = field(default_factory=list)
    truth: bool | None = None  # the ground truth of the violated constraint at the last tick

    def __str__(self) -> str:
        return f"constraint violated at {self.sim_time_s:.2f} s: {self.constraint}"


class StepDeadline(Exception):
    """Raised by the skill task when sim time reaches the step's deadline."""

    def __init__(self, kind: str, sim_time_s: float) -> None:
        super().__init__(f"{kind} at {sim_time_s:.2f} s")
        self.kind = kind  # "time_limit" or "replan"
        self.sim_time_s = sim_time_s


class TimeLimitReached(Exception):
    """The episode ran out of sim time (20 s tabletop, 90 s room)."""


class DetectorUnavailable(Exception):
    """Too many detector ticks in a row got no answer (the fault policy's last step)."""


class NoAlternative(Exception):
    """Every step the planner could take now was refused in this state (engine/refusals.py)."""


class MonitoredBlind(Exception):
    """More of the episode's detector ticks were missed than ``max_missed_tick_share`` allows: its
    outcome would be judged on a world the monitor mostly did not see (an overloaded detector)."""


class StepLimitReached(Exception):
    """The episode ran more steps than ``max_steps`` (a planner that keeps choosing refused skills)."""
