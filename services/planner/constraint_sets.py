"""Constraint sets over a plan (paper D, Table 10): accumulate, add (+), remove (-), correct.

The set written with step n is monitored while step n+1 runs (D). When a violation interrupts a
step, the set monitored during the re-planned step is the set that was monitored during the
interrupted step, minus what the feedback contradicts (and what stood on it), minus the block an
interrupted place was letting go of (D.3: after the detector reports the collapse, the planner
re-picks the lower block, so the placed block is no longer held).
"""

from doremi.language import ConstraintParseError, Predicate, parse_constraint, parse_skill, SkillParseError
from schemas.planner import HistoryEntry

from services.planner.tasks import UnknownTaskError, parse_task

MISALIGNMENT_KINDS = ("violation", "detector")


def try_parse(text: str) -> Predicate | None:
    try:
        return parse_constraint(text)
    except ConstraintParseError:
        return None


def misalignments(entry: HistoryEntry) -> list[str]:
    """The violation and detector texts reported while this step ran (Algorithm 1, line 8)."""
    return [f.text for f in entry.feedback if f.kind in MISALIGNMENT_KINDS]


def interrupted(entry: HistoryEntry) -> bool:
    """A step stopped by a misalignment, or judged failed by a success detector."""
    return bool(misalignments(entry)) or any(
        f.kind == "success" and f.text.strip().lower().startswith("no") for f in entry.feedback
    )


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
        task = parse_task(instruction)
    except UnknownTaskError:
        return []
    return ["no obstacle in the front"] if task.family == "obstacle_avoidance" else []


def corrected_constraints(instruction: str, history: list[HistoryEntry]) -> list[str]:
    """The set to monitor while the step planned after ``history`` runs."""
    if not history:
        return initial_constraints(instruction)
    last = history[-1]
    if not interrupted(last):
        return list(last.constraints)
    before = list(history[-2].constraints) if len(history) > 1 else initial_constraints(instruction)
    reported = [p for p in map(try_parse, misalignments(last)) if p is not None]
    parsed = [(text, try_parse(text)) for text in before]
    broken = [p for _, p in parsed if p is not None and any(contradicts(p, r) for r in reported)]
    dropped = set(broken) | _dependents(broken, [p for _, p in parsed if p is not None])
    released = _released_by(last.step)
    kept = []
    for text, p in parsed:
        if p is None:
            continue
        if p in dropped or (released and p.name == "holding" and p.args[0] == released and not p.negated):
            continue
        kept.append(text)
    return kept


def _released_by(step: str) -> str | None:
    try:
        skill = parse_skill(step)
    except SkillParseError:
        return None
    return skill.obj if skill.verb == "place" else None


def diff(previous: list[str], new: list[str]) -> tuple[list[str], list[str]]:
    """(added, removed) between two sets, compared as predicates so phrasing does not matter."""

    def key(text: str) -> Predicate | str:
        return try_parse(text) or text.strip().lower()

    before = {key(t) for t in previous}
    after = {key(t) for t in new}
    added = [t for t in new if key(t) not in before]
    removed = [t for t in previous if key(t) not in after]
    return added, removed
