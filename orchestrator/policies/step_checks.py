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
  again. A wrong "yes" is caught by the check before "Done" (``DoReMi.run``). The question waits
  until a dropped block can have landed (:data:`DROP_SETTLE_S` after the drop was first seen):
  asked while the block still falls, "is it in the fixture?" is "no" for a block about to land
  there, and the planner would fetch it back. "It fell where it belonged" is two facts, at the
  target *and* out of the hand: when the violation was "the robot is holding X" of the step's own
  X, a "yes" is believed only if a fresh frame still says X is not held. Otherwise the violation's
  "no" answers were the wrong ones (docs/results.md, "Table 2, learned detector room-v5": a food
  held low over the plate read "not holding" and then "on the plate", and the planner moved on
  with it in the hand), and the planner re-plans from the violation alone.
"""

from language import SkillParseError, parse_skill
from orchestrator.engine import Episode
from orchestrator.engine.step import StepResult
from orchestrator.policies.feedback import ask_success, holding_constraint, negation_of, success_constraint
from schemas.planner import Feedback

STEP_END_K = 1
"""One "no" at a step's end makes a violation: the scene is still, as for IM's one success question."""

DROP_SETTLE_S = 0.4
"""Sim seconds from a drop until the dropped block is at rest, known from the drop, not the sim: a
place carries its block at most ~0.2 m above where it lands (the tabletop's transit height), a free
fall of sqrt(2 h / g) = 0.2 s, and a cube that lands on the fixture's rim or on a block tips over
and stops within about as long again. Counted from the violation's first "no" frame, (k - 1) Δt
before the violation was raised, so the wait after it is 0.2 s at Δt = 0.2 s, k = 2. Waited only
when the effect is asked, i.e. after a place's violation."""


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
    ctx = episode.step_context
    first_no_s = result.violation.sim_time_s - (ctx.ensemble_k - 1) * ctx.detector_period_s
    await episode.idle(max(0.0, first_no_s + DROP_SETTLE_S - episode.sim_time_s))
    if await ask_success(episode, step) is not True:
        return []
    held = _held_object_constraint(step)
    if held == result.violation.constraint and await episode.check_success(step, held) is True:
        return []  # still held: the effect cannot have happened, the violation was the wrong answer
    return [Feedback(kind="detector", text=question)]


def _held_object_constraint(step: str) -> str | None:
    """ "The robot is holding X" for the object X a step carries, None for a step without one."""
    try:
        obj = parse_skill(step).obj
    except SkillParseError:
        return None
    return holding_constraint(obj) if obj else None
