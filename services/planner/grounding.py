"""Constraint texts grounded in the scene's admissible phrases (what the sim's checker knows)."""

from doremi.language import Predicate, render_constraint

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
