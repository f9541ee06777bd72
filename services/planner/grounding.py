"""Constraint texts grounded in the scene's admissible phrases (what the sim's checker knows)."""

from language import Predicate, render_constraint
from services.planner.constraint_sets import try_parse


def ground_constraints(texts: list[str], admissible: list[str]) -> list[str]:
    """Each text → the admissible phrase with the same predicate, else its canonical phrasing."""
    by_predicate: dict[Predicate, str] = {}
    for phrase in admissible:
        p = try_parse(phrase)
        if p is not None:
            by_predicate.setdefault(p, phrase)
    out: list[str] = []
    for text in texts:
        p = try_parse(text)
        grounded = by_predicate.get(p, render_constraint(p)) if p is not None else text
        if grounded not in out:
            out.append(grounded)
    return out


def _contradict(a: Predicate, b: Predicate) -> bool:
    """Two facts that cannot hold at once: one gripper, one support per object, no cycles."""
    if a.name == b.name and a.args == b.args:
        return a.negated != b.negated
    if a.negated or b.negated:
        return False
    placed = ("on", "in")
    if a.name == "holding" and b.name == "holding":
        return True
    if a.name in placed and b.name in placed:
        return a.args[0] == b.args[0] or (a.args[0] == b.args[1] and a.args[1] == b.args[0])
    if {a.name, b.name} <= {"holding", *placed} and "holding" in (a.name, b.name):
        return a.args[0] == b.args[0]
    return False


def phrase_conflicts(phrases: list[str]) -> list[set[int]]:
    """For each phrase, the indices of the phrases it contradicts (so decoding never writes both)."""
    parsed = [try_parse(p) for p in phrases]
    return [
        {j for j, q in enumerate(parsed) if j != i and p is not None and q is not None and _contradict(p, q)}
        for i, p in enumerate(parsed)
    ]
