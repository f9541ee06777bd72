"""Constraint texts as a planner writes them, phrasing varied (paper D.2, Table 10), for labelled rows.

Every phrasing is checked against the shared parser, so a row's text always means its predicate.
"""

import random

from language import ConstraintParseError, Predicate, display_name, parse_constraint, render_constraint

_POSITIVE = {
    "holding": ["The robot is holding {x}", "robot is holding the {x}", "The robot holds the {x}", "holding {x}"],
    "on": ["The {x} is on the {y}", "{x} on {y}", "the {x} is on top of the {y}"],
    "in": ["The {x} is in the {y}", "{x} in {y}", "the {x} is inside the {y}"],
    "near": ["The robot is near the {x}", "robot is close to the {x}"],
    "obstacle_ahead": ["There is an obstacle in the front", "obstacle ahead"],
}
_NEGATIVE = {
    "holding": ["The robot is not holding {x}", "robot is not holding the {x}"],
    "on": ["The {x} is not on the {y}", "{x} is not on {y}"],
    "in": ["The {x} is not in the {y}", "{x} is not inside the {y}"],
    "near": ["The robot is not near the {x}", "robot is not close to the {x}"],
    "obstacle_ahead": ["no obstacle in the front", "There is no obstacle ahead"],
}


def constraint_text(p: Predicate, rng: random.Random) -> str:
    """A varied phrasing of ``p`` that parses back to ``p``; the canonical rendering when none does."""
    templates = (_NEGATIVE if p.negated else _POSITIVE).get(p.name, [])
    names = {"x": display_name(p.args[0]) if p.args else "", "y": display_name(p.args[1]) if len(p.args) > 1 else ""}
    for template in rng.sample(templates, len(templates)):
        text = template.format(**names)
        try:
            if parse_constraint(text) == p:
                return text
        except ConstraintParseError:
            continue
    return render_constraint(p)
