"""The symbolic planner's belief state, replayed from the history (paper D.3).

A step's intended effect is believed when it ran to its end; a step interrupted by a
misalignment (``[Constraint violation: ...]``, ``[Detector: ...]``) or judged failed
(``[Success: no]``) is not, but for a pick that ran to its end while the report after it speaks of
another object (``grasp_stands``), and every reported text that parses as a predicate
(violations, detector reports, the sim's refusal reasons, scene descriptions) overrides what was
believed.

A place lets its block go only when it ran to its end (``constraint_sets.place_released``): a
``[Detector: ...]`` report comes after the step (D.3: the green block was released, then the
stack fell), a ``[Constraint violation: ...]`` stopped the skill mid-way and the sim keeps a held
block held when it aborts a skill, so the planner puts that block down before it re-picks.

A support fact (``X on Y``, ``X in Y``) is the only support of X: it ends every other support of
X believed before and X being held (a scene's "the red block is on the table" undoes "the red
block is on the blue block").
"""

from dataclasses import dataclass, field

from language import Predicate, Skill
from schemas.planner import HistoryEntry
from services.planner.constraint_sets import (
    MISALIGNMENT_KINDS,
    grasp_stands,
    interrupted,
    place_released,
    refusal_facts,
    refusal_reasons,
    try_parse,
    unreachable_object,
)
from services.planner.skills import try_parse_skill

_SIDES = ("left", "right", "front")


@dataclass
class Belief:
    holding: str | None = None
    relations: dict[tuple[str, str, str], bool] = field(default_factory=dict)
    near: str | None = None
    heading: int = 0
    """Obstacle detours: quarter turns away from the task's heading (right +1, left -1)."""
    last_step: Skill | None = None
    last_interrupted: bool = False
    obstacle_side: str | None = None
    """Where the last misalignment put an obstacle, when it said so."""
    lost: dict[str, int] = field(default_factory=dict)
    """How often each object was reported not held since the robot last went to it."""
    unreachable: set[str] = field(default_factory=set)
    """Objects the sim said no pose of the robot reaches (fell under a table, rolled away)."""

    def holds(self, rel: str, x: str, y: str) -> bool:
        return self.relations.get((rel, x, y), False)

    def set_relation(self, rel: str, x: str, y: str, value: bool) -> None:
        if value:
            for key, held in list(self.relations.items()):
                if held and key[0] in ("on", "in") and key[1] == x and key != (rel, x, y):
                    self.relations[key] = False
        self.relations[(rel, x, y)] = value
        if not value:
            self._drop_what_stood_on(x)

    def _drop_what_stood_on(self, obj: str) -> None:
        """A block that left its support takes whatever was stacked on it along (D.3)."""
        for (rel, x, y), value in list(self.relations.items()):
            if value and rel == "on" and y == obj:
                self.relations[(rel, x, y)] = False
                self._drop_what_stood_on(x)


def _apply_effect(belief: Belief, skill: Skill, completed: bool, released: str | None) -> None:
    if skill.verb == "pick" and skill.obj:
        if completed:
            belief.holding = skill.obj
            for key, value in list(belief.relations.items()):
                if value and key[1] == skill.obj:
                    belief.set_relation(key[0], key[1], key[2], False)
    elif skill.verb == "place" and skill.obj and skill.target:
        if released is not None and belief.holding == released:
            belief.holding = None
        rel = "in" if skill.target == "fixture" else "on"
        if completed:
            belief.set_relation(rel, skill.obj, skill.target, True)
            belief.near = skill.target
    elif skill.verb == "go_to":
        belief.near = skill.target if completed else None
        if completed and skill.target:
            belief.lost.pop(skill.target, None)
    elif skill.verb == "turn":
        belief.heading += 1 if skill.direction == "right" else -1


def _apply_report(belief: Belief, text: str) -> None:
    lowered = text.lower()
    if "obstacle" in lowered and not lowered.strip().startswith("no "):
        belief.obstacle_side = next((side for side in _SIDES if side in lowered), "front")
        return
    predicate = try_parse(text)
    if predicate is not None:
        apply_predicate(belief, predicate)


def apply_predicate(belief: Belief, p: Predicate) -> None:
    if p.name == "holding":
        obj = p.args[0]
        if not p.negated:
            belief.holding = obj
            belief.unreachable.discard(obj)
        elif belief.holding == obj:
            belief.holding = None
            belief.lost[obj] = belief.lost.get(obj, 0) + 1
            # A dropped object lies where the robot is (D.2: it picks it up again at once); lost
            # twice without going to it, it may be out of reach (or the pick failed): go to it.
            belief.near = obj if belief.lost[obj] == 1 else None
    elif p.name in ("on", "in"):
        if not p.negated and belief.holding == p.args[0]:
            belief.holding = None
        belief.set_relation(p.name, p.args[0], p.args[1], not p.negated)
    elif p.name == "near":
        belief.near = None if p.negated else p.args[0]


def _apply_scene(belief: Belief, text: str) -> None:
    """A scene description (Inner Monologue's descriptor) lists facts; the robot can be near several
    things at once ("near the purple box, near place A"), so the place it went to stays its
    'near' while the scene confirms it, instead of whichever near-fact came last."""
    near: list[str] = []
    for part in text.split(","):
        predicate = try_parse(part)
        if predicate is None or predicate.name == "obstacle_ahead":
            continue
        if predicate.name == "near" and not predicate.negated:
            near.append(predicate.args[0])
            continue
        apply_predicate(belief, predicate)
    if near and belief.near not in near:
        belief.near = near[0]


def replay(history: list[HistoryEntry]) -> Belief:
    belief = Belief()
    for entry in history:
        skill = try_parse_skill(entry.step)
        stopped = interrupted(entry)
        belief.obstacle_side = None
        if skill is not None:
            completed = not stopped or grasp_stands(entry, skill)
            _apply_effect(belief, skill, completed=completed, released=place_released(entry, skill))
        for feedback in entry.feedback:
            if feedback.kind in MISALIGNMENT_KINDS:
                _apply_report(belief, feedback.text)
            elif feedback.kind == "scene":
                _apply_scene(belief, feedback.text)
        # The sim's own reason for refusing the step is ground truth; a detector's answer about the
        # same frame may be wrong ("not holding" while the sim says "already holding"), so it wins.
        for reason in refusal_reasons(entry):
            for predicate in refusal_facts(reason):
                apply_predicate(belief, predicate)
            if (lost := unreachable_object(reason)) is not None:
                belief.unreachable.add(lost)
        belief.last_step = skill
        belief.last_interrupted = stopped
    return belief
