"""A ground-truth world per task family that runs planned steps with the sim's disturbances.

It stands in for a sim episode when planning states are generated in bulk: it tracks what holds
(what the robot holds, what stands on what, where the robot is, which way it faces), applies each
step with the disturbances of paper 5.1 and 5.2 drawn from the episode's rates (a drop while
carrying, place noise that makes a block fall off, a stack that collapses, a pick that grasps
nothing, an obstacle that appears, a detector that reports a violation that did not happen) and
answers with the feedback an episode's planner is sent for it, in the sim's and the
orchestrator's wording (``orchestrator/policies/feedback.py``): ``[Constraint violation: ...]``
for the monitor stopping a skill, ``[Detector: ...]`` for a step-end check, ``[Success: no, <the
sim's reason>]`` for a refused skill and ``[Success: no]`` for a failed success check.

Inner Monologue is played on both scenes and periodic re-planning in the room, the baselines
that re-plan from a scene descriptor (5.1, 5.2.3): Inner Monologue (a success answer after every
step, yes or no, and the scene) and periodic
re-planning (a step cut off by the 3 s re-plan marked ``[Success: no]``, whether or not its
effect happened by then, and the scene after every step). Neither monitors constraints, so what
DoReMi's monitor would report (a drop, a pick that grasped nothing) shows as a failed step and in
the scene; the scene is the ground truth written by ``language.scene_text``, as the orchestrator's
``describe_state`` writes it, with the scene's objects outside the task (``World.others``: the
tabletop's other blocks on the table; the room's other foods, boxes and distractors, which the
robot may stand near, and where a walk cut off by the re-plan may stop). Their skills
run open loop as the sim's do (C.1, ``services/sim/skills/base.py``): a walk whose load drops on
the way still arrives (its success answer is yes; the scene shows the empty hand); a pick while
holding and a place with nothing held run without effect and without the sim's reason, which no
detector of theirs gives; Inner Monologue reads a bare ``[Success: no]`` for them, for a drop and
for an empty grasp, periodic re-planning only the scene.
"""

import random
from collections.abc import Sequence
from dataclasses import dataclass, field

from language import Predicate, Skill, display_name, render_constraint, scene_text
from language.goals import Goal
from language.scenes import ROOM_DISTRACTORS
from schemas.planner import Feedback
from services.planner.constraint_sets import refusal_reason, try_parse
from services.planner.skills import try_parse_skill

_NOT_A_PLACE = ("hand", "floor", "table")
"""Where an object is that the room's scene descriptor names no place for."""
_KNOCK_OFF = 0.3
"""The share of misplaced blocks that knock the block under them off as well (Table 1's 3 cm place
noise, Inner Monologue: "Place the cyan block on the gray block [Success: no]", then a scene with
the gray block on the table beside the green one it stood on)."""
_ROLLED_AWAY = 0.5
"""The share of foods and boxes that, dropped or pushed by a grasp that missed, come to rest beyond
the arm's reach of where the robot stopped though still near it (the scene's "near" is wider than
the reach): the next pick is refused "out of the arm's reach from here" and the expert walks to the
object (Table 2, prepare food: "Pick up strawberry [Success: no, the strawberry is out of the arm's
reach from here]" after a drop, where the adapter then left the strawberry for the next food)."""


@dataclass(frozen=True)
class Disturbances:
    """Per-step probabilities of each disturbance in one episode."""

    drop: float = 0.0
    place_noise: float = 0.0
    collapse: float = 0.0
    pick_failure: float = 0.0
    obstacle: float = 0.0
    false_alarm: float = 0.0
    unreachable: float = 0.0

    @classmethod
    def draw(cls, rng: random.Random, level: float) -> "Disturbances":
        """Rates scaled by ``level`` (0: none), each disturbance on or off at random."""
        on = lambda high: round(rng.uniform(0.3, 1.0) * high * level, 3) if rng.random() < 0.7 else 0.0  # noqa: E731
        return cls(on(0.35), on(0.3), on(0.2), on(0.3), on(0.6), on(0.15), on(0.3))


def _negated(p: Predicate) -> str:
    return render_constraint(Predicate(p.name, p.args, not p.negated))


def _holding(obj: str, negated: bool = False) -> str:
    return render_constraint(Predicate("holding", (obj,), negated))


@dataclass
class World:
    """What holds now; ``step`` applies one planned skill and returns its feedback."""

    task: Goal
    rng: random.Random
    rates: Disturbances
    check_style: str = "doremi"
    """"doremi": step-end checks as [Detector: ...]; "success": a failed check as [Success: no];
    "monologue" and "periodic" (room only): Inner Monologue's and periodic re-planning's feedback."""
    cut: float = 0.0
    """"periodic": the chance that the re-plan cuts a step off."""
    held: str | None = None
    support: dict[str, str] = field(default_factory=dict)
    """Tabletop: block -> what it stands on (a block, "table", "fixture"). Room: object -> place."""
    near: str | None = None
    unreachable: set[str] = field(default_factory=set)
    heading: int = 0
    walked: bool = False
    faced: bool = False
    """Obstacle course: a turn back has found the obstacle just passed (once an episode)."""
    missed: str | None = None
    """A block a pick failed to grasp without anyone noticing yet (found by the next step's monitor)."""
    beyond_reach: str | None = None
    """Room: a dropped or pushed object the robot is near but cannot reach until it walks to it."""
    others: tuple[str, ...] = ()
    """The scene's objects outside the task, which its descriptor names as the sim's does
    (``dataset.surroundings``; the room's distractors when none are given)."""

    def __post_init__(self) -> None:
        if self.task.scene == "tabletop" or self.task.family != "obstacle_avoidance":
            home = "table"
            self.support = {obj: home for obj in self.task.objects}
            if self.task.family == "move_box":
                self.support = {obj: self.task.source for obj in self.task.objects}
        if self.task.scene == "room" and not self.others:
            self.others = ROOM_DISTRACTORS

    def chance(self, p: float) -> bool:
        return p > 0 and self.rng.random() < p

    # -- the feedback kinds ------------------------------------------------------------------
    @staticmethod
    def refused(reason: str) -> list[Feedback]:
        return [Feedback(kind="success", text=f"no, {reason}")]

    @property
    def describes_scene(self) -> bool:
        return self.check_style in ("monologue", "periodic")

    def unmet(self, reason: str) -> list[Feedback]:
        """A pick while holding or a place with nothing held: refused with the sim's reason where the
        policy has a monitor or step-end check to tell (DoReMi's, the success detector's), run open
        loop without effect where it only reads a scene (``step`` turns the failure into what it
        hears: Inner Monologue's success answer says no, periodic re-planning hears nothing)."""
        return self.failed() if self.describes_scene else self.refused(reason)

    @staticmethod
    def failed() -> list[Feedback]:
        """A success detector's "no": the step did not do what it was for."""
        return [Feedback(kind="success", text="no")]

    def failed_check(self, text: str) -> list[Feedback]:
        """A step-end check that found the step's effect missing."""
        return self.failed() if self.check_style != "doremi" else [Feedback(kind="detector", text=text)]

    def false_alarm(self, monitored: list[str]) -> list[Feedback] | None:
        """The detector reports a monitored constraint violated although it holds: the skill stops."""
        facts = [p for p in map(try_parse, monitored) if p is not None and p.name != "obstacle_ahead"]
        if not facts or self.describes_scene or not self.chance(self.rates.false_alarm):
            return None
        return [Feedback(kind="violation", text=_negated(self.rng.choice(facts)))]

    # -- stepping ----------------------------------------------------------------------------
    def step(self, text: str, monitored: list[str], written: Sequence[str] = ()) -> list[Feedback]:
        """Run the skill ``text`` while ``monitored`` constraints are watched (those the steps so far
        wrote); ``written``, the constraints written with this step, are what DoReMi's step-end
        check asks."""
        skill = try_parse_skill(text)
        if skill is None:
            return []
        if not self.describes_scene:
            return self._apply(skill, monitored, written)
        # The re-plan's timer cuts off whatever runs, a turn too (in the sim a 3 s cut ends a turn part
        # of the way; the expert walks on after it, 439c49e, where P5, never shown one, turned again).
        cut = self.check_style == "periodic" and self.chance(self.cut)
        if cut and self.rng.random() >= 0.3:  # cut off before its effect (else just after it)
            reported = self._interrupt(skill)
        else:
            reported = self._apply(skill, monitored, written)
        if any(refusal_reason(f) is not None for f in reported):
            feedback = reported  # a skill the sim failed (out of reach, nowhere to stand): every policy is told why
        elif cut or (reported and (self.check_style == "monologue" or skill.verb == "go_forward")):
            # cut off by the re-plan, or a walk an obstacle stopped: the step did not run to its end;
            # or Inner Monologue's success answer on a drop, an empty grasp or an unmet precondition
            # (a pick or place ran open loop to its end: periodic re-planning asks no question, its
            # scene tells)
            feedback = self.failed()
        else:
            feedback = [Feedback(kind="success", text="yes")] if self.check_style == "monologue" else []
        return feedback + [Feedback(kind="scene", text=self.scene())]

    def _interrupt(self, skill: Skill) -> list[Feedback]:
        """A step stopped part of the way: a move ends between places, a walk short of where it
        went, half the time beside something it passed that the task does not name (Table 2's
        periodic episodes: "Go to plate [Success: no]" with the scene "near banana", a food of the
        room outside the task); a pick or a place leaves the hand as it was."""
        if skill.verb == "go_to":
            passed = self.others and self.rng.random() < 0.5
            self.near = self.rng.choice(self.others) if passed else None
        return []

    def scene(self) -> str:
        """What the scene descriptor reports: held, then what rests on the task's places, then near;
        on the tabletop held, then where every block rests (``_tabletop_scene``)."""
        if self.task.scene == "tabletop":
            return self._tabletop_scene()
        facts = [Predicate("holding", (self.held,))] if self.held else []
        resting = [(o, s) for o, s in self.support.items() if s not in _NOT_A_PLACE]
        self.rng.shuffle(resting)
        facts += [Predicate("on", (o, s)) for o, s in resting]
        near = []
        if self.near is not None:
            place = self.support.get(self.near)
            near = [self.near] + [o for o, s in self.support.items() if self.near in (s, place) and o != self.near]
            near += [place] if place is not None and place not in _NOT_A_PLACE else []
            near += [self.rng.choice(self.others)] if self.others and self.rng.random() < 0.4 else []
            self.rng.shuffle(near)
        facts += [Predicate("near", (n,)) for n in dict.fromkeys(near)]
        return scene_text(facts)

    def _tabletop_scene(self) -> str:
        """As the sim's tabletop descriptor: "The robot is holding cyan block, The green block is on
        the table, The gray block is on the green block, ...", the task's blocks, then the others."""
        facts = [Predicate("holding", (self.held,))] if self.held else []
        for block in (*self.task.objects, *self.others):
            support = self.support.get(block, "table")
            if support != "hand":
                facts.append(Predicate("in" if support == "fixture" else "on", (block, support)))
        return scene_text(facts)

    def _apply(self, skill: Skill, monitored: list[str], written: Sequence[str]) -> list[Feedback]:
        if self.task.family == "obstacle_avoidance":
            return self._walk(skill, written)
        if skill.verb in ("pick", "place") and (alarm := self.false_alarm(monitored)) is not None:
            return alarm
        if self.task.scene == "tabletop":
            return self._pick(skill) if skill.verb == "pick" else self._place(skill)
        return self._room(skill)

    def _on_top_of(self, obj: str) -> str | None:
        return next((b for b, s in self.support.items() if s == obj), None)

    def _fall(self, obj: str) -> None:
        """A block falls to the table, and what stood on it with it."""
        above = self._on_top_of(obj)
        self.support[obj] = "table"
        if above is not None:
            self._fall(above)

    def _pick(self, skill: Skill) -> list[Feedback]:
        obj = skill.obj or ""
        if self.held is not None:
            return self.unmet(f"the robot is already holding the {self.held}")
        if (above := self._on_top_of(obj)) is not None:
            return self.refused(f"the {above} is on the {obj}")
        if self.chance(self.rates.pick_failure):
            way = self.rng.random()
            if way < 0.35 and not self.describes_scene:  # a scene shows the empty hand at once
                self.missed = obj
                return []
            return self.failed_check(_holding(obj, negated=True))
        self.held, self.support[obj] = obj, "hand"
        return []

    def _place(self, skill: Skill) -> list[Feedback]:
        obj, target = skill.obj or "", skill.target or "table"
        if self.held != obj:
            if self.missed == obj:
                self.missed = None
                return [Feedback(kind="violation", text=_holding(obj, negated=True))]
            return self.unmet(
                f"the robot is not holding the {obj}" + (f" (it holds the {self.held})" if self.held else "")
            )
        if target == "fixture" and (blocker := self._on_top_of("fixture")) is not None:
            return self.refused(f"the fixture is occupied by the {blocker}")
        if self.chance(self.rates.drop):
            self.held = None
            self.support[obj] = "table"
            return [Feedback(kind="violation", text=_holding(obj, negated=True))]
        self.held = None
        self.support[obj] = target
        rel = "in" if target == "fixture" else "on"
        lower = self.support.get(target)
        if target not in ("table", "fixture") and lower not in (None, "hand") and self.chance(self.rates.collapse):
            self._fall(target)
            return [Feedback(kind="detector", text=_negated(Predicate("on", (target, lower))))]
        if target != "table" and self.chance(self.rates.place_noise):
            self._fall(obj)
            if lower not in (None, "hand", "table") and self.describes_scene and self.chance(_KNOCK_OFF):
                self._fall(target)  # the block it landed askew on is knocked off too; the scene shows it
            return self.failed_check(_negated(Predicate(rel, (obj, target))))
        return []

    def _room(self, skill: Skill) -> list[Feedback]:
        if skill.verb == "go_to":
            target = skill.target or ""
            if target in self.unreachable:
                return self.refused(
                    f"the {target} lies on the floor where the arm cannot reach it from anywhere the robot can stand"
                )
            if self.held is not None and self.chance(self.rates.drop):
                if not self.describes_scene:
                    return self._drop_here()  # the walk's monitor stops the robot where it fell
                self.support[self.held] = "floor"  # unmonitored, the walk goes on without its load
                self.held = None
            self.near, self.beyond_reach = target, None
            return []
        if skill.verb == "pick":
            obj = skill.obj or ""
            if self.held is not None:
                return self.unmet(f"the robot is already holding the {self.held}")
            if self.near != obj or self.beyond_reach == obj:
                return self.refused(f"the {obj} is out of the arm's reach from here")
            if self.chance(self.rates.pick_failure):
                self._may_roll_away(obj)
                return self.failed_check(_holding(obj, negated=True))
            self.held, self.support[obj] = obj, "hand"
            return []
        if skill.verb == "place":
            obj, target = skill.obj or "", skill.target or ""
            if self.held != obj:
                return self.unmet(
                    f"the robot is not holding the {obj}" + (f" (it holds the {self.held})" if self.held else "")
                )
            if self.near != target:
                return self.refused(f"the {display_name(target)} is out of the arm's reach from here")
            if self.chance(self.rates.drop):
                return self._drop_here()
            self.held, self.support[obj] = None, target
            return []
        return []

    def _drop_here(self) -> list[Feedback]:
        obj = self.held or ""
        self.held, self.support[obj], self.near = None, "floor", obj
        if self.chance(self.rates.unreachable):
            self.unreachable.add(obj)
        else:
            self._may_roll_away(obj)
        return [Feedback(kind="violation", text=_holding(obj, negated=True))]

    def _may_roll_away(self, obj: str) -> None:
        if self.chance(_ROLLED_AWAY):
            self.beyond_reach = obj

    def _walk(self, skill: Skill, written: Sequence[str]) -> list[Feedback]:
        if skill.verb == "turn":
            before, self.heading = self.heading, self.heading + (1 if skill.direction == "right" else -1)
            # DoReMi's step-end check asks the constraint written with the turn ("no obstacle in the
            # front") and can find a turn back towards the finish facing the obstacle just passed
            # (in the sim's Table 2 episodes: "Turn left [D: There is an obstacle in the front]"
            # after a side step, 3 of 24 DoReMi episodes at d = 0.6); the expert then turns out
            # again and steps further. As likely as a walk meeting an obstacle, once an episode, and
            # only a turn back: more would leave the expert turning to and fro, which the sim never shows.
            asked = [p for p in map(try_parse, written) if p is not None and p.name == "obstacle_ahead" and p.negated]
            back = abs(self.heading) < abs(before)
            if asked and back and not self.faced and self.check_style == "doremi" and self.chance(self.rates.obstacle):
                self.faced = True
                return [Feedback(kind="detector", text=_negated(asked[0]))]
            return []
        if skill.verb == "go_forward":
            # As likely while turned 45 degrees as straight on (a detour can meet a second
            # obstacle), half as likely at 90: the expert's turn back after a side step is learnt.
            blocked = self.rates.obstacle if abs(self.heading) <= 1 else self.rates.obstacle / 2
            if self.chance(blocked):
                return [Feedback(kind="violation", text="There is an obstacle in the front")]
            self.walked = True
        return []
