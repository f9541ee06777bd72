"""The policy interface."""

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from orchestrator.engine.episode import Episode


class Policy(ABC):
    name: str
    monitors: bool = False  # whether steps run beside the constraint monitor

    @abstractmethod
    async def run(self, episode: "Episode") -> str:
        """Plan and execute until the task is over; returns why it ended ('done', 'plan_complete').

        The episode raises TimeLimitReached, service failures and cancellation through this.
        """
