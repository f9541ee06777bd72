"""DoReMi (Algorithm 1): plan a step, run it beside the constraint monitor, re-plan at once on a
violation with ``[Constraint violation: ...]`` in the history.

Which constraints are monitored (paper D: "the n-th generated constraint is used for the
(n+1)-th skill"; schemas/planner.py: ``PlanResponse.constraints`` is the set to monitor while
the *next* step runs):

- step 1 runs unmonitored ("(0) Start, [Constraint:]");
- after a step that ended normally, the next step is monitored with the constraints of the plan
  response of the step that just ended;
- after a violation the set that was being monitored is kept, minus the violated constraint,
  minus every constraint the detector last answered unsatisfied, minus those the aborted skill
  ended by its own effect: the aborted step never produced its own post-conditions, and the
  constraints known broken are what the re-plan is about;
- "Done" is accepted only when the set it inherits holds: it is checked with the robot idle,
  Δt apart, until one tick finds every constraint satisfied or one is answered "no" k times in
  a row (a violation: appended to the last step's history entry, and the LLM re-plans).

With ``detector="oracle"`` the monitor asks the sim's ground truth: the upper bound.
"""

from typing import TYPE_CHECKING

from schemas.planner import Feedback, HistoryEntry
from orchestrator.engine.episode import negation_of
from orchestrator.policies.base import Policy

if TYPE_CHECKING:
    from orchestrator.engine.episode import Episode


class DoReMi(Policy):
    name = "doremi"
    monitors = True

    async def run(self, episode: "Episode") -> str:
        active: list[str] = []
        while True:
            plan = await episode.plan()
            if plan.done:
                failed_check = await episode.verify_done(active) if episode.history else None
                if failed_check is None:
                    return "done"
                # the last step did not leave what it promised: re-plan with the violation
                last = episode.history[-1]
                last.feedback.append(Feedback(kind="violation", text=negation_of(failed_check.violation.constraint)))
                active = failed_check.still_trusted
                continue
            result = await episode.execute(plan.step, monitor=active)
            entry = HistoryEntry(step=plan.step, constraints=plan.constraints)
            if result.violation is not None:
                # Algorithm 1 line 8: the violation goes into the prompt, and the LLM re-plans at once.
                entry.feedback.append(Feedback(kind="violation", text=negation_of(result.violation.constraint)))
                active = result.still_trusted
            else:
                active = list(plan.constraints)
            episode.history.append(entry)
