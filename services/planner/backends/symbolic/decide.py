"""A deterministic planner for the task families (paper 5.1, 5.2.1), written in D.2's phrasing.

It reads the same history the language models read, keeps a belief state (``belief.py``) and
plans the next skill towards the task's goal, re-planning from whatever the violation reports
say (D.3: after "[Detector: the red block is not on the brown block]" it re-picks the red block).
The constraints it writes with a step are the facts that must stay true while the next step
runs (D, Table 10): the block it holds (+ after a pick, - after a place) and, on the tabletop,
every goal relation already achieved.
"""

from dataclasses import dataclass

from language import Predicate, Skill, render_constraint
from language.goals import Goal
from services.planner.backends.symbolic.belief import Belief
from services.planner.prompt import DONE
from services.planner.skills import find_admissible, forward_skills

NO_OBSTACLE = render_constraint(Predicate("obstacle_ahead", (), negated=True))


class NoAdmissibleSkill(LookupError):
    """The planned step is not among the scene's admissible skills."""


@dataclass(frozen=True)
class Decision:
    step: str
    constraints: list[str]


def goals(task: Goal) -> list[tuple[str, str, str]]:
    """Goal relations in the order they must be achieved."""
    if task.family == "stack_in_order":
        # D.2/D.3: the first block named stays on the table; each next one goes on the previous.
        return [("on", upper, lower) for lower, upper in zip(task.objects, task.objects[1:])]
    if task.family == "pick_place":
        return [(task.relation, task.objects[0], task.target)]
    if task.family in ("move_box", "prepare_food"):
        return [("on", obj, task.target or "plate") for obj in task.objects]
    return []


def _first_unmet(task: Goal, belief: Belief) -> tuple[str, str, str] | None:
    """The first goal not yet achieved, skipping objects the sim said no pose reaches (room)."""
    return next((g for g in goals(task) if not belief.holds(*g) and g[1] not in belief.unreachable), None)


def _tabletop(task: Goal, belief: Belief) -> Skill | None:
    goal = _first_unmet(task, belief)
    if goal is None:
        return Skill("place", obj=belief.holding, target="table") if belief.holding else None
    _, obj, target = goal
    if belief.holding == obj:
        return Skill("place", obj=obj, target=target)
    if belief.holding is not None:
        return Skill("place", obj=belief.holding, target="table")
    return Skill("pick", obj=obj)


def _room_objects(task: Goal, belief: Belief) -> Skill | None:
    """Fetch each object to its target. An object the sim said no pose reaches is skipped and,
    when only such objects remain, the plan ends (Done): re-trying "Go to" it cannot succeed and
    would only run the episode into its step limit; the sim's goal check reports the failure."""
    goal = _first_unmet(task, belief)
    carried = belief.holding
    if goal is None and carried is None:
        return None
    if carried is not None:
        target = next((y for _, x, y in goals(task) if x == carried), goal[2] if goal else task.target)
        if belief.near == target:
            return Skill("place", obj=carried, target=target)
        return Skill("go_to", target=target)
    _, obj, _ = goal
    if belief.near == obj:
        return Skill("pick", obj=obj)
    return Skill("go_to", target=obj)


def _turn(direction: str) -> Skill:
    return Skill("turn", direction=direction)  # type: ignore[arg-type]


def _obstacle_step(belief: Belief) -> Skill | str:
    """Walk to the finish line, turning away from what blocks the way (D.2's first example:
    "Go forward, [Constraint violation: obstacle on the left], Turn right, Go forward, Done").

    Turns are the sim's 45-degree turns. An obstacle ahead at the start: turn away from it; again
    while turned: turn further (at most 90 degrees); at 90 degrees a forward walk is a side step,
    after which the robot turns back. A walk that ends unobstructed at most 45 degrees off the
    heading has crossed the finish line ("Go forward" walks on past it). Returns a Skill, DONE
    or "forward".
    """
    last = belief.last_step
    heading = belief.heading
    back = _turn("left" if heading > 0 else "right")
    if last is None or last.verb not in ("go_forward", "turn"):
        return "forward"
    # A walk stopped before its end was blocked. A turn is blocked only when an obstacle is reported
    # in front at its end (DoReMi's step-end check of the constraint written with the turn): then
    # turn further. A turn cut off for another reason (periodic re-planning's timer, 5.2.3, marks
    # it "[Success: no]") saw no obstacle; treated as blocked, the robot turned back and forth to
    # the step limit.
    blocked = belief.last_interrupted if last.verb == "go_forward" else belief.obstacle_side is not None
    if last.verb == "turn" and not blocked:
        return "forward"
    if not blocked:
        return DONE if abs(heading) <= 1 else back
    if heading == 0:
        return _turn("left" if belief.obstacle_side == "right" else "right")
    if abs(heading) < 2:
        return _turn("right" if heading > 0 else "left")
    return back


def _forward(task: Goal, admissible: list[str]) -> str:
    """D.2's plain "Go forward" (on past the finish line); else the walk of the task's distance."""
    options = forward_skills(admissible)
    if not options:
        raise NoAdmissibleSkill("no 'Go forward' skill is admissible")
    plain = [text for d, text in options if d is None]
    if plain:
        return plain[0]
    exact = [text for d, text in options if task.distance_m is not None and abs(d - task.distance_m) < 1e-6]
    return exact[0] if exact else max(options, key=lambda o: o[0])[1]


def _ground(skill: Skill, admissible: list[str]) -> str:
    text = find_admissible(skill, admissible)
    if text is None:
        raise NoAdmissibleSkill(f"the planned step {_describe(skill)} is not an admissible skill")
    return text


def _describe(skill: Skill) -> str:
    parts = [skill.verb, skill.obj, skill.target, skill.direction]
    return " ".join(p for p in parts if p)


def _constraints_after(task: Goal, belief: Belief, skill: Skill) -> list[str]:
    """The set written with this step: what the next step must not break (D, Table 10)."""
    if task.family == "obstacle_avoidance":
        return [NO_OBSTACLE] if skill.verb == "turn" else []
    holding = belief.holding
    if skill.verb == "pick":
        holding = skill.obj
    elif skill.verb == "place" and holding == skill.obj:
        holding = None
    out = [render_constraint(Predicate("holding", (holding,)))] if holding else []
    if task.scene == "tabletop":
        achieved = dict(belief.relations)
        if skill.verb == "pick":
            achieved = {k: v for k, v in achieved.items() if k[1] != skill.obj}
        for rel, x, y in goals(task):
            placed_now = skill.verb == "place" and skill.obj == x and skill.target == y
            if achieved.get((rel, x, y), False) or placed_now:
                out.append(render_constraint(Predicate(rel, (x, y))))
            else:
                break
    return out


def decide(task: Goal, belief: Belief, admissible: list[str]) -> Decision:
    """The next step (an admissible skill string or 'Done') and the constraints written with it."""
    if task.family == "obstacle_avoidance":
        planned = _obstacle_step(belief)
        if planned == DONE:
            return Decision(DONE, [])
        if planned == "forward":
            return Decision(_forward(task, admissible), [])
        return Decision(_ground(planned, admissible), _constraints_after(task, belief, planned))
    skill = _tabletop(task, belief) if task.scene == "tabletop" else _room_objects(task, belief)
    if skill is None:
        return Decision(DONE, [])
    return Decision(_ground(skill, admissible), _constraints_after(task, belief, skill))
