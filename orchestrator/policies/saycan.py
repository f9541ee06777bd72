"""SayCan (5.1, 5.2.3): decompose the instruction once, then execute every step open loop."""

from orchestrator.engine import Episode, Policy


class SayCan(Policy):
    name = "saycan"

    async def run(self, episode: Episode) -> str:
        plan = await episode.plan_full()
        for step in plan.steps:
            await episode.execute(step.step)
        return "plan_complete"
