"""Constraint sets over a plan (paper D, Table 10): accumulate, add (+), remove (-), correct.

The set written with step n is monitored while step n+1 runs (D). When a misalignment is
reported for a step, the set monitored during the re-planned step is the set that was monitored
during that step, minus what the feedback contradicts (and what stood on it), minus the block a
place let go of.

Whether a place let its block go depends on when the misalignment was reported:

- ``[Detector: ...]`` (kind ``detector``) is D.3's after-step report: step 4 "Place the green
  block on the red block" ran to its end, then the detector saw the collapse; the green block was
  released, and the planner re-picks the lower block.
- ``[Constraint violation: ...]`` (kind ``violation``) is DoReMi's monitor stopping the skill
  mid-way (Algorithm 1, line 8): the sim aborts the skill and a held block stays held, unless the
  feedback itself says it is not held (a drop, or the release the place had already made).
- ``[Success: no, <reason>]`` is the sim refusing or failing the skill with its reason: nothing
  was let go of either; the reason tells what the robot holds.
"""

import re

from language import ConstraintParseError, Predicate, Skill, SkillParseError, parse_constraint, parse_skill
from language.goals import GoalError, parse_goal
from schemas.planner import Feedback, HistoryEntry

MISALIGNMENT_KINDS = ("violation", "detector")
# The room sim says an object is out of reach in two ways: refusing a pick before it starts
# ("the lemon is out of the arm's reach from here") and failing one mid-way ("the purple box is
# out of reach; go to it first"). Either means the robot is not near it.
OUT_OF_REACH = re.compile(r"^(?:the )?(?P<obj>.+?) is out of (?:the arm's )?reach\b")
# A go-to refused because no pose reaches the object ("the banana lies on the floor where the arm
# cannot reach it from anywhere the robot can stand", "... under the north table, where the arm
# cannot lift it out"): the object does not move by itself, so going to it again cannot help.
UNREACHABLE = re.compile(r"^(?:the )?(?P<obj>.+?) lies .*\bwhere the arm cannot (?:reach|lift) it\b")


def try_parse(text: str) -> Predicate | None:
    try:
        return parse_constraint(text)
    except ConstraintParseError:
        return None


def misalignments(entry: HistoryEntry) -> list[str]:
    """The violation and detector texts reported while this step ran (Algorithm 1, line 8)."""
    return [f.text for f in entry.feedback if f.kind in MISALIGNMENT_KINDS]


def refusal_reason(feedback: Feedback) -> str | None:
    """The sim's reason for a failed or refused skill, sent as ``[Success: no, <reason>]``."""
    text = feedback.text.strip()
    return text[3:].strip() if feedback.kind == "success" and text.lower().startswith("no,") else None


def refusal_reasons(entry: HistoryEntry) -> list[str]:
    """The sim's reasons for a failed or refused skill of this step."""
    return [reason for f in entry.feedback if (reason := refusal_reason(f)) is not None]


def refusal_facts(reason: str) -> list[Predicate]:
    """What a sim's refusal says about the robot, in predicates: "the robot is already holding the
    green block" → holding(green block); "the robot is not holding the red block (it holds the
    green block)" → not holding(red block), holding(green block); "the lemon is out of the arm's
    reach from here" → not near(lemon); "the green block is on the red block" → on(green, red)."""
    text = reason.strip().rstrip(".").replace(" already ", " ")
    parts = [text]
    if (far := OUT_OF_REACH.match(text)) is not None:
        parts = [f"the robot is not near {far['obj']}"]
    if " (it holds the " in text:
        head, held = text.split(" (it holds the ", 1)
        parts = [head, f"the robot is holding the {held.rstrip(')')}"]
    return [p for p in map(try_parse, parts) if p is not None]


def unreachable_object(reason: str) -> str | None:
    """The object a refusal says no pose of the robot can reach, if it says so."""
    found = UNREACHABLE.match(reason.strip())
    return found["obj"] if found is not None else None


def reported_facts(entry: HistoryEntry) -> list[Predicate]:
    """Every fact the feedback of a step reports: misalignments and the sim's refusal reasons."""
    facts = [p for p in map(try_parse, misalignments(entry)) if p is not None]
    for reason in refusal_reasons(entry):
        facts += refusal_facts(reason)
    return facts


def stopped_mid_skill(entry: HistoryEntry) -> bool:
    """The monitor aborted the step, or the sim refused or failed it: a held block is still held."""
    return any(f.kind == "violation" for f in entry.feedback) or bool(refusal_reasons(entry))


def place_released(entry: HistoryEntry, skill: Skill | None) -> str | None:
    """The block a place let go of: it ran to its end, even when its effect was reported missing."""
    if skill is None or skill.verb != "place" or stopped_mid_skill(entry):
        return None
    return skill.obj


def failed_check(feedback: Feedback) -> bool:
    """A success detector's answer that the step failed ("no", "no, <reason>")."""
    return feedback.kind == "success" and feedback.text.strip().lower().startswith("no")


def interrupted(entry: HistoryEntry) -> bool:
    """A step stopped by a misalignment, or judged failed by a success detector."""
    return bool(misalignments(entry)) or any(failed_check(f) for f in entry.feedback)


def grasp_stands(entry: HistoryEntry, skill: Skill | None) -> bool:
    """A pick that ran to its end holds its block although a report came after it, when no report
    speaks of that block: DoReMi's step-end check asks every constraint written with the pick, so
    "[Detector: the maroon block is not on the teal block]" after "Pick the gold block" says the
    stack below fell, not that the grasp failed, and the robot still holds the gold block (believed
    not held, the planner would pick the maroon block with the gold one on the tool)."""
    if skill is None or skill.verb != "pick" or stopped_mid_skill(entry):
        return False
    if any(failed_check(f) for f in entry.feedback):
        return False
    reported = [try_parse(text) for text in misalignments(entry)]
    return all(p is not None and skill.obj not in p.args for p in reported)


def contradicts(a: Predicate, b: Predicate) -> bool:
    return a.name == b.name and a.args == b.args and a.negated != b.negated


def _dependents(broken: list[Predicate], predicates: list[Predicate]) -> set[Predicate]:
    """Everything stacked on an object whose support relation broke, transitively."""
    fallen = {p.args[0] for p in broken if p.name in ("on", "in") and not p.negated}
    out: set[Predicate] = set()
    changed = True
    while changed:
        changed = False
        for p in predicates:
            if p not in out and p.name == "on" and not p.negated and p.args[1] in fallen:
                out.add(p)
                fallen.add(p.args[0])
                changed = True
    return out


def initial_constraints(instruction: str) -> list[str]:
    """What '(0) Start, [Constraint: ...]' monitors during step 1 (D.2: obstacle avoidance)."""
    try:
        task = parse_goal(instruction)
    except GoalError:
        return []
    return ["no obstacle in the front"] if task.family == "obstacle_avoidance" else []


def corrected_constraints(instruction: str, history: list[HistoryEntry]) -> list[str]:
    """The set to monitor while the step planned after ``history`` runs."""
    if not history:
        return initial_constraints(instruction)
    last = history[-1]
    if not interrupted(last):
        return list(last.constraints)
    before = corrected_constraints(instruction, history[:-1])  # what was monitored while it ran
    reported = reported_facts(last)
    parsed = [(text, try_parse(text)) for text in before]
    broken = [p for _, p in parsed if p is not None and any(contradicts(p, r) for r in reported)]
    dropped = set(broken) | _dependents(broken, [p for _, p in parsed if p is not None])
    released = _released_by(last)
    kept = []
    for text, p in parsed:
        if p is None:
            continue
        if p in dropped or (released and p.name == "holding" and p.args[0] == released and not p.negated):
            continue
        kept.append(text)
    return kept


def _released_by(entry: HistoryEntry) -> str | None:
    try:
        skill = parse_skill(entry.step)
    except SkillParseError:
        return None
    return place_released(entry, skill)


def diff(previous: list[str], new: list[str]) -> tuple[list[str], list[str]]:
    """(added, removed) between two sets, compared as predicates so phrasing does not matter."""

    def key(text: str) -> Predicate | str:
        return try_parse(text) or text.strip().lower()

    before = {key(t) for t in previous}
    after = {key(t) for t in new}
    added = [t for t in new if key(t) not in before]
    removed = [t for t in previous if key(t) not in after]
    return added, removed
