"""CLIPort-style repeat (5.1): the open-loop decomposition, each step repeated until the success
detector (the detector asked about the step's intended effect) says it worked."""

from typing import TYPE_CHECKING

from orchestrator.policies.base import Policy

if TYPE_CHECKING:
    from orchestrator.engine.episode import Episode


class RepeatUntilSuccess(Policy):
    name = "repeat"

    async def run(self, episode: "Episode") -> str:
        plan = await episode.plan_full()
        for step in plan.steps:
            while True:
                await episode.execute(step.step)
                if await episode.check_success(step.step) is not False:
                    break
        return "plan_complete"
