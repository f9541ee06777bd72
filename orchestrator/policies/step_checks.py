"""DoReMi's checks around a step's end (docs/results.md "Paired episodes").

Algorithm 1 monitors a step's constraints while it runs; two moments fall between the monitor's
ticks and were left to the next step's monitor, which made DoReMi slower than Inner Monologue:

- **the end of a step that ran to its end.** The constraints written with the step (paper D: what
  the next step must not break — "the robot is holding the red block" after a pick) are asked
  once, with the robot idle, as IM's success question is (5.1). A block dropped in the pick's
  lift is then found before the place starts, as IM finds it, instead of 0.25–0.45 s into the
  place. One "no" is enough here (k = 1, not the monitor's k = 2): the paper's ensemble of "2
  consecutive time-step images" (C.1) guards against one wrong answer on a moving scene; with the
  robot idle the second frame, Δt later, shows the same still scene and adds little evidence,
  while waiting for it costs Δt per misalignment — eq. (2)'s p_d λ μ Δt, paid where IM pays
  nothing (measured in docs/results.md "Paired episodes"). A wrong "no" costs one re-plan, as IM's
  wrong "no" does. When they hold (the usual case) the check costs no sim time: one detector tick.
- **after a violation, before the re-plan.** The step's intended effect is asked once (its success
  question). A block that fell in the last centimetres of its place lands where it belonged; the
  planner is told so (``[Detector: the red block is in the fixture]``, D.3) and does not fetch it
  again. A wrong "yes" is caught by the check before "Done" (``DoReMi.run``).
"""

from orchestrator.engine import Episode
from orchestrator.engine.step import StepResult
from orchestrator.policies.feedback import ask_success, negation_of, success_constraint
from schemas.planner import Feedback

STEP_END_K = 1
"""One "no" at a step's end makes a violation: the scene is still, as for IM's one success question."""


async def check_step_end(
    episode: Episode, constraints: list[str], result: StepResult, *, k: int = STEP_END_K
) -> list[Feedback]:
    """After a step that ran to its end: its written ``constraints`` asked (k "no" in a row make a
    violation; one, above); a violation as an after-step ``[Detector: ...]`` report (D.3)."""
    if result.outcome != "succeeded" or not constraints:
        return []
    failed = await episode.verify_done(constraints, k=k)
    if failed is None:
        return []
    return [Feedback(kind="detector", text=negation_of(failed.violation.constraint))]


async def check_effect_after_violation(
    episode: Episode, step: str, result: StepResult, told: list[Feedback]
) -> list[Feedback]:
    """After a violation: whether the step's intended effect happened anyway (a drop into the
    fixture). Not asked when the planner is ``told`` it already (a pick's own grasp)."""
    if result.violation is None:
        return []
    question = success_constraint(step)
    if question is None or question == result.violation.constraint or any(f.text == question for f in told):
        return []
    if await ask_success(episode, step) is True:
        return [Feedback(kind="detector", text=question)]
    return []
