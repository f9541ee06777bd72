"""DoReMi (Algorithm 1): plan a step, run it beside the constraint monitor, re-plan at once on a
violation with ``[Constraint violation: ...]`` in the history.

Which constraints are monitored is the planner's bookkeeping (paper D: "the n-th generated
constraint is used for the (n+1)-th skill"): each step runs monitored by the
``PlanResponse.active_constraints`` of the plan that chose it — for step 1 the "(0) Start" set
(D.2: "no obstacle in the front" for obstacle avoidance), after a normal step the previous
response's ``constraints``, after a misalignment the set the planner corrected from the feedback.
Within a step, a constraint the running skill ends by its own 'grasped'/'released' effect is no
violation (``engine/step.py``).

"Done" is accepted only when its active set holds: it is checked with the robot idle, Δt apart,
until one tick finds every constraint satisfied or one is answered "no" k times in a row. The
last step ran to its end, so that finding is an after-step report, ``[Detector: ...]`` on the last
step's history entry as in D.3, and the LLM re-plans.

A step that ran to its end has its written constraints checked at once, and after a violation
the step's intended effect is asked before the re-plan (``step_checks.py``); ``end_check``,
``effect_check`` and ``step_end_k`` are the ablation of docs/results.md ("Paired episodes").

With ``detector="oracle"`` the monitor asks the sim's ground truth: the upper bound.
"""

from orchestrator.engine import Episode, Policy
from orchestrator.policies.feedback import negation_of, step_feedback
from orchestrator.policies.step_checks import STEP_END_K, check_effect_after_violation, check_step_end
from schemas.planner import Feedback, HistoryEntry


class DoReMi(Policy):
    name = "doremi"
    monitors = True

    def __init__(self, end_check: bool = True, effect_check: bool = True, step_end_k: int = STEP_END_K) -> None:
        self.end_check = end_check
        self.effect_check = effect_check
        self.step_end_k = step_end_k

    async def run(self, episode: Episode) -> str:
        while True:
            plan = await episode.plan()
            if plan.done:
                failed_check = await episode.verify_done(plan.active_constraints) if episode.history else None
                if failed_check is None:
                    return "done"
                # D.3: the last step completed, then the detector found what it promised broken
                episode.history[-1].feedback.append(
                    Feedback(kind="detector", text=negation_of(failed_check.violation.constraint))
                )
                continue
            result = await episode.execute(plan.step, monitor=plan.active_constraints)
            # Algorithm 1 line 8: a violation goes into the prompt, and the LLM re-plans at once
            feedback = step_feedback(result)
            if self.end_check:
                feedback += await check_step_end(episode, plan.constraints, result, k=self.step_end_k)
            if self.effect_check:
                feedback += await check_effect_after_violation(episode, plan.step, result, feedback)
            episode.history.append(HistoryEntry(step=plan.step, constraints=plan.constraints, feedback=feedback))
