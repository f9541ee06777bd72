"""Task families read from the instruction (paper 5.1, 5.2.1): goal and skill vocabulary.

The symbolic planner needs the goal; the CLI and the recorded planning states need the skills
and constraint phrases a sim session would offer for the same instruction.
"""

import re
from dataclasses import dataclass, field

from language import Predicate, display_name, parse_constraint, render_constraint

_STACK = re.compile(r"^stack (?:the )?blocks in the order of (?P<colours>.+?)\.?$", re.IGNORECASE)
_PICK_PLACE = re.compile(
    r"^pick (?:up )?the (?P<obj>.+?) and (?:place|put) it (?P<rel>in|on|into|onto) the (?P<target>.+?)\.?$",
    re.IGNORECASE,
)
_REACH = re.compile(r"^reach the finish line,? which is (?P<d>\d+(?:\.\d+)?) ?m in front of you\.?$", re.IGNORECASE)
_MOVE = re.compile(r"^move the (?P<obj>.+?) from (?P<src>place \w) to (?P<dst>place \w)\.?$", re.IGNORECASE)
_FOODS = re.compile(r"^put the (?P<foods>.+?) on the (?P<target>\w+)\.?$", re.IGNORECASE)
_LIST_SPLIT = re.compile(r",\s*(?:and\s+)?|\s+and\s+")


class UnknownTaskError(ValueError):
    """An instruction that names none of the task families."""


@dataclass(frozen=True)
class Task:
    """A task family and its parameters, parsed from the instruction."""

    family: str
    scene: str
    objects: tuple[str, ...]
    target: str | None = None
    distance_m: float | None = None
    extras: dict = field(default_factory=dict, compare=False)


def _names(text: str) -> list[str]:
    return [part.strip().lower() for part in _LIST_SPLIT.split(text.strip()) if part.strip()]


def parse_task(instruction: str) -> Task:
    """'Stack blocks in the order of blue, red, and green' → stack_in_order over three blocks."""
    text = instruction.strip()
    if m := _STACK.match(text):
        colours = [c.removesuffix(" block") for c in _names(m.group("colours"))]
        return Task("stack_in_order", "tabletop", tuple(f"{c} block" for c in colours))
    if m := _PICK_PLACE.match(text):
        rel = "in" if m.group("rel").lower() in ("in", "into") else "on"
        return Task(
            "pick_place", "tabletop", (m.group("obj").lower(),), target=m.group("target").lower(), extras={"rel": rel}
        )
    if m := _REACH.match(text):
        return Task("obstacle_avoidance", "room", (), distance_m=float(m.group("d")))
    if m := _MOVE.match(text):
        return Task(
            "move_box",
            "room",
            (m.group("obj").lower(),),
            target=m.group("dst").lower(),
            extras={"source": m.group("src").lower()},
        )
    if m := _FOODS.match(text):
        return Task("prepare_food", "room", tuple(_names(m.group("foods"))), target=m.group("target").lower())
    raise UnknownTaskError(
        f"instruction {instruction!r} names no known task: expected 'Stack blocks in the order of ...', "
        "'Pick the X and place it in the Y', 'Reach the finish line which is N m in front of you', "
        "'Move the X from place A to place B' or 'Put the X, Y and Z on the plate'"
    )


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


def vocabulary(task: Task) -> tuple[list[str], list[str]]:
    """Admissible skills and constraint phrases a session of this task would offer."""
    if task.family == "stack_in_order":
        return tabletop_vocabulary(list(task.objects), ["fixture"])
    if task.family == "pick_place":
        others = [c for c in ("red", "blue", "green") if f"{c} block" not in task.objects][:1]
        blocks = list(task.objects) + [f"{c} block" for c in others]
        return tabletop_vocabulary(blocks, [task.target or "fixture"])
    if task.family == "obstacle_avoidance":
        return room_vocabulary([], [], task.distance_m)
    if task.family == "move_box":
        return room_vocabulary(list(task.objects), [task.extras["source"], task.target or "place b"], None)
    return room_vocabulary(list(task.objects), [task.target or "plate"], None)
