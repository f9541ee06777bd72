"""What the planner is told about the steps it planned (Algorithm 1, line 8; D.2, D.3; the
orchestrator README "What the planner is told"), and the success detector's question of a step
(the baselines' feedback, 5.1). The policies speak this vocabulary; the engine does not.
"""

from typing import TYPE_CHECKING

from language import Predicate, SkillParseError, parse_constraint, parse_skill, render_constraint
from orchestrator.engine.negation import negation_of
from schemas.planner import Feedback

if TYPE_CHECKING:
    from orchestrator.engine import Episode
    from orchestrator.engine.step import StepResult

__all__ = ["ask_success", "holding_constraint", "negation_of", "step_feedback", "success_constraint"]


def holding_constraint(obj: str, *, negated: bool = False) -> str:
    """ "The robot is [not] holding X", as the planner writes it."""
    return render_constraint(Predicate("holding", (obj,), negated=negated))


def success_constraint(skill: str) -> str | None:
    """The success question of a step, from its intended effect (the success detector of CLIPort/IM)."""
    try:
        parsed = parse_skill(skill)
    except SkillParseError:
        return None
    if parsed.verb == "pick" and parsed.obj:
        return holding_constraint(parsed.obj)
    if parsed.verb == "place" and parsed.obj and parsed.target:
        relation = "in" if parsed.target == "fixture" else "on"  # the room's plate is a support, as the sim judges it
        return render_constraint(parse_constraint(f"{parsed.obj} is {relation} {parsed.target}"))
    if parsed.verb == "go_to" and parsed.target:
        return render_constraint(parse_constraint(f"robot is near {parsed.target}"))
    return None


async def ask_success(episode: "Episode", skill: str, *, oracle: bool = False) -> bool | None:
    """The success detector (5.1): the step's intended effect asked of the detector (or, ``oracle``,
    of the ground truth); None when the step has no effect to ask about."""
    question = success_constraint(skill)
    if question is None:
        return None
    return await episode.check_success(skill, question, oracle=oracle)


def step_feedback(result: "StepResult") -> list[Feedback]:
    """What the planner is told about a step it planned (Algorithm 1, line 8; planner README):

    - a violation: ``[Constraint violation: <negated constraint>]``, and what the aborted skill had
      already done by its own effect (a place that released its block, a pick that grasped), as
      ``[Detector: The robot is [not] holding X]``: the sim keeps a held block held on abort, so
      the planner assumes nothing was let go of unless it is told;
    - a skill the sim refused or failed: ``[Success: no, <the sim's reason>]``, so the planner
      does not plan it again as if it had run.
    """
    out: list[Feedback] = []
    if result.violation is not None:
        out.append(Feedback(kind="violation", text=negation_of(result.violation.constraint)))
        for kind, obj in result.own_effects[-1:]:
            out.append(Feedback(kind="detector", text=holding_constraint(obj, negated=kind == "released")))
    elif result.outcome == "failed":
        out.append(Feedback(kind="success", text=f"no, {result.reason}"[:500] if result.reason else "no"))
    return out
