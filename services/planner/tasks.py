"""The skill vocabulary of a task's goal (paper 5.1, 5.2.1): what a sim session would offer.

The goal itself is read by the parser the sim shares (``language.goals``); the CLI and the
recorded planning states need the skills and constraint phrases a sim session would offer for it.
"""

from language import Predicate, display_name, parse_constraint, render_constraint
from language.goals import Goal


def tabletop_vocabulary(blocks: list[str], receptacles: list[str]) -> tuple[list[str], list[str]]:
    """The skills and constraint phrases of a tabletop scene (the sim's phrasing)."""
    skills = [f"Pick the {b}" for b in blocks]
    constraints = [render_constraint(Predicate("holding", (b,))) for b in blocks]
    for b in blocks:
        for other in blocks:
            if other != b:
                skills.append(f"Place the {b} on the {other}")
                constraints.append(render_constraint(Predicate("on", (b, other))))
        for r in receptacles:
            skills.append(f"Place the {b} in the {r}")
            constraints.append(render_constraint(Predicate("in", (b, r))))
        skills.append(f"Place the {b} on the table")
        constraints.append(render_constraint(Predicate("on", (b, "table"))))
    return skills, _with_negations(constraints)


def _with_negations(texts: list[str]) -> list[str]:
    """Each phrase and its negation, as the sim's checker offers them."""
    out = []
    for text in texts:
        p = parse_constraint(text)
        out += [text, render_constraint(Predicate(p.name, p.args, not p.negated))]
    return out


def room_vocabulary(
    objects: list[str], places: list[str], finish_distance_m: float | None
) -> tuple[list[str], list[str]]:
    """The skills and constraint phrases of a room scene (the sim's phrasing).

    The obstacle course offers walking and turning; the other room tasks offer going to,
    picking up and putting down.
    """
    if finish_distance_m is not None:
        skills = ["Go forward", f"Go forward {finish_distance_m:g}m", "Turn left", "Turn right", "Stand still"]
        return skills, _with_negations([render_constraint(Predicate("obstacle_ahead", (), negated=True))])
    skills = [f"Go to {display_name(p)}" for p in places]
    constraints = []
    for o in objects:
        skills += [f"Go to {o}", f"Pick up {o}"]
        constraints.append(render_constraint(Predicate("holding", (o,))))
        for p in places:
            skills.append(f"Put {o} on {display_name(p)}")
            constraints.append(render_constraint(Predicate("on", (o, p))))
    return skills + ["Stand still"], _with_negations(constraints)


def vocabulary(goal: Goal) -> tuple[list[str], list[str]]:
    """Admissible skills and constraint phrases a session of this goal would offer."""
    if goal.family == "stack_in_order":
        return tabletop_vocabulary(list(goal.objects), ["fixture"])
    if goal.family == "pick_place":
        others = [c for c in ("red", "blue", "green") if f"{c} block" not in goal.objects][:1]
        blocks = list(goal.objects) + [f"{c} block" for c in others]
        return tabletop_vocabulary(blocks, [goal.target])
    if goal.family == "obstacle_avoidance":
        return room_vocabulary([], [], goal.distance_m)
    if goal.family == "move_box":
        return room_vocabulary(list(goal.objects), [goal.source, goal.target], None)
    return room_vocabulary(list(goal.objects), [goal.target], None)
