"""Inner Monologue (5.1, 5.2.3): re-plan after every step, with the success detector's answer and
a scene description in the history. ``oracle=True`` is IM-Oracle: both from the ground truth."""

from orchestrator.engine import Episode, Policy
from orchestrator.policies.feedback import ask_success, step_feedback
from schemas.planner import Feedback, HistoryEntry


class InnerMonologue(Policy):
    name = "inner_monologue"

    def __init__(self, oracle: bool = False) -> None:
        self.oracle = oracle
        if oracle:
            self.name = "im_oracle"

    async def run(self, episode: Episode) -> str:
        while True:
            plan = await episode.plan()
            if plan.done:
                return "done"
            result = await episode.execute(plan.step)
            feedback = []
            if result.outcome == "failed":
                # The sim refused or failed the skill: its reason, as every policy is told (the
                # success detector would only guess what the sim already said).
                feedback += step_feedback(result)
            else:
                success = await ask_success(episode, plan.step, oracle=self.oracle)
                if success is not None:
                    feedback.append(Feedback(kind="success", text="yes" if success else "no"))
            feedback.append(Feedback(kind="scene", text=(await episode.describe_scene(oracle=self.oracle))[:500]))
            episode.history.append(HistoryEntry(step=plan.step, constraints=plan.constraints, feedback=feedback))
