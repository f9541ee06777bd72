"""Periodic re-plan (5.2.3): re-plan every ``period_s`` of sim time (3 s) — the running skill is
aborted for it — and after every step, with the scene descriptor's feedback in the history. A
step cut off by the re-plan is marked ``[Success: no]``: the orchestrator knows it did not finish."""

from orchestrator.engine import Episode, Policy
from orchestrator.policies.feedback import step_feedback
from schemas.planner import Feedback, HistoryEntry


class PeriodicReplan(Policy):
    name = "periodic"

    def __init__(self, period_s: float = 3.0) -> None:
        self.period_s = period_s

    async def run(self, episode: Episode) -> str:
        next_replan = episode.sim_time_s + self.period_s
        while True:
            plan = await episode.plan()
            if plan.done:
                return "done"
            result = await episode.execute(plan.step, replan_at_s=next_replan)
            while next_replan <= episode.sim_time_s + 1e-9:
                next_replan += self.period_s
            feedback = []
            if result.outcome == "aborted_replan":
                feedback.append(Feedback(kind="success", text="no"))  # cut off by the re-plan, not finished
            elif result.outcome == "failed":
                feedback += step_feedback(result)  # the sim's reason, so the skill is not re-planned blindly
            feedback.append(Feedback(kind="scene", text=(await episode.describe_scene())[:500]))
            episode.history.append(HistoryEntry(step=plan.step, constraints=plan.constraints, feedback=feedback))
