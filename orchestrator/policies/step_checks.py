"""DoReMi's checks around a step's end (docs/design.md "DoReMi at a step's end").

Algorithm 1 monitors a step's constraints while it runs; two moments fall between the monitor's
ticks and were left to the next step's monitor, which made DoReMi slower than Inner Monologue:

- **the end of a step that ran to its end.** The constraints written with the step (paper D: what
  the next step must not break — "the robot is holding the red block" after a pick) are checked at
  once, with the robot idle, k "no" in a row as every DoReMi detection (C.1). A block dropped in
  the pick's lift is then found before the place starts, as IM's success question finds it,
  instead of 0.25–0.45 s into the place. When they hold (the usual case) the check costs no sim
  time: one detector tick.
- **after a violation, before the re-plan.** The step's intended effect is asked once (its success
  question). A block that fell in the last centimetres of its place lands where it belonged; the
  planner is told so (``[Detector: the red block is in the fixture]``, D.3) and does not fetch it
  again. A wrong "yes" is caught by the check before "Done" (``DoReMi.run``).
"""

from orchestrator.engine import Episode
from orchestrator.engine.step import StepResult
from orchestrator.policies.feedback import ask_success, negation_of, success_constraint
from schemas.planner import Feedback


async def check_step_end(episode: Episode, constraints: list[str], result: StepResult) -> list[Feedback]:
    """After a step that ran to its end: its written ``constraints`` checked at once; a violation as
    an after-step ``[Detector: ...]`` report (D.3)."""
    if result.outcome != "succeeded" or not constraints:
        return []
    failed = await episode.verify_done(constraints)
    if failed is None:
        return []
    return [Feedback(kind="detector", text=negation_of(failed.violation.constraint))]


async def check_effect_after_violation(episode: Episode, step: str, result: StepResult) -> list[Feedback]:
    """After a violation: whether the step's intended effect happened anyway (a drop into the fixture)."""
    if result.violation is None:
        return []
    question = success_constraint(step)
    if question is None or question == result.violation.constraint:
        return []
    if await ask_success(episode, step) is True:
        return [Feedback(kind="detector", text=question)]
    return []
