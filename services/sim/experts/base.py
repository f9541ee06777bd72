"""What every scripted expert is: the next step from ground truth, told how its last step ended."""

from dataclasses import dataclass, field
from typing import ClassVar, Protocol

from schemas.sim import StateResponse


@dataclass
class Step:
    """A skill and the constraints that must hold while it runs (empty: nothing to monitor)."""

    skill: str
    constraints: list[str] = field(default_factory=list)


class Expert(Protocol):
    """Reads only a :class:`StateResponse` (and remembers its own last step), so one expert runs the
    same on an in-process :class:`services.sim.session.Session` and over the sim's HTTP API."""

    # Whether its steps carry constraints (the room's, D.2); the tabletop expert's carry none.
    constrained: ClassVar[bool]

    def next_step(self, state: StateResponse) -> Step | None:
        """The next step, or None when the goal holds."""

    def observe(self, skill: str, end_state: str) -> None:
        """The end state (succeeded, failed, aborted, or still running at the time limit) of its last step."""
