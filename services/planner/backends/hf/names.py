"""Object names behind slots (``o1``, ``o2``, ...) in everything the fine-tuned planner reads.

A model fine-tuned on a few palettes does not copy a name it never met: it answered "Place the
pink block on the green block" where the task said "cyan". So the fine-tuned planner never reads
an object's own name. Each object of a request gets a slot in the order the instruction names it
(``o1`` first: the bottom of a stack, the first food on the plate's list), every text the model
reads (task line, history, feedback, state line, admissible skills and constraints, grounding
candidates) names the slot instead, and the answer is mapped back through the admissible texts.
"Stack blocks in the order of teal, red, and gold" then reads "Stack blocks in the order of o1,
o2, and o3" like every other three-block stack: the planner generalises to any colour or food by
construction, and the order of a goal is the order of its slots.

What a slot stands for: a block's or box's colour word ("teal" in "teal block", so the canonical
stack instruction's bare colours are hidden too), unless that word is also an object of the
request (the room's orange and orange box), then the whole name; a food's whole name ("green
apple"). Places (the fixture, the plate, place A) are not objects and stay as they are.

Numbers get slots of their own (``n1``, ``n2``, ...) in grounding, where the candidates differ by
a distance: the model answered "10m" for "9m", "14m" for "12m" when it had to copy the digits, and
picks "n1m" for the instruction's first number whatever its value. A number's slot stands for its
value, so "9", "9.0" and "9m" read the same.
"""

import random
import re
from dataclasses import dataclass, field
from functools import lru_cache

from language.goals import GoalError, parse_goal
from schemas.planner import Feedback, HistoryEntry, PlanRequest
from services.planner.constraint_sets import try_parse
from services.planner.skills import try_parse_skill

_KINDS = (" block", " box")
RENUMBER_SPAN = 5
"""The most objects a task of the five families names (a plate of five foods)."""
_NUMBER = re.compile(r"(?<![\w.])\d+(?:\.\d+)?(?![\d]|\.\d)")
"""A number standing on its own or before a unit ("9", "12.5", "9m"), not the digits of a slot."""


@dataclass(frozen=True)
class Names:
    """A request's objects and their slots: ``hide`` writes a text with slots."""

    slots: dict[str, str]
    """The hidden word (lower case) -> its slot text ("teal" -> "o1", "orange box" -> "o2 box")."""
    numbers: dict[str, str] = field(default_factory=dict)
    """A number's value (as ``f"{value:g}"`` writes it) -> its slot ("9" -> "n1"); grounding only."""

    @classmethod
    def of(cls, instruction: str, objects: list[str]) -> "Names":
        """Slots for ``objects``, numbered in the order ``instruction`` first names them (those it
        does not name after them, in the order given)."""
        unique = list(dict.fromkeys(o.lower() for o in objects))
        keys: dict[str, str] = {}  # the hidden word -> what replaces it, without the slot number
        for obj in unique:
            colour, kind = _split(obj)
            if kind and colour not in unique:
                keys.setdefault(colour, "")
            else:
                keys.setdefault(obj, kind)
        named = [m.group(0).lower() for m in _pattern(tuple(keys)).finditer(instruction)] if keys else []
        ordered = list(dict.fromkeys(named + list(keys)))
        return cls({key: f"o{n}{keys[key]}" for n, key in enumerate(ordered, start=1)})

    @classmethod
    def of_request(cls, request: PlanRequest) -> "Names":
        return cls.of(request.instruction, request_objects(request))

    @classmethod
    def of_candidates(cls, instruction: str, candidates: list[str]) -> "Names":
        """Slots for a grounding call: the objects of its candidate goals."""
        objects: list[str] = []
        for candidate in candidates:
            try:
                objects += parse_goal(candidate).objects
            except GoalError:
                continue
        values = [_value(m) for m in _NUMBER.finditer(" ".join([instruction, *candidates]))]
        numbers = {value: f"n{n}" for n, value in enumerate(dict.fromkeys(values), start=1)}
        return cls(cls.of(instruction, objects).slots, numbers)

    def renumbered(self, rng: random.Random) -> "Names":
        """The same objects behind the same slots numbered in a random order (training only:
        ``learned/train.py --renumber``). With slots always in the order of mention, a slot's number
        says where an object comes in the task, and a model may learn the number instead of reading:
        the fifth food, ``o5``, is the rarest slot of the data, and with four foods on the plate the
        model went back to ``o4`` where the state line said ``free o5``. Renumbered, every slot
        stands at every place of the task line, the history and the state, so what is next is read
        from them. Numbers are drawn from 1 to ``RENUMBER_SPAN`` at least, so a two-block stack
        may read ``o5`` and ``o2``. The planner itself always numbers by mention."""
        count = len(self.slots)  # one slot an object, numbered 1..count in this order (``of``)
        drawn = iter(rng.sample(range(1, max(count, RENUMBER_SPAN) + 1), count))
        return Names({key: re.sub(r"^o\d+", f"o{next(drawn)}", slot) for key, slot in self.slots.items()}, self.numbers)

    def hide(self, text: str) -> str:
        if self.slots:
            text = _pattern(tuple(self.slots)).sub(lambda m: self.slots[m.group(0).lower()], text)
        if self.numbers:
            text = _NUMBER.sub(lambda m: self.numbers.get(_value(m), m.group(0)), text)
        return text

    def show(self, text: str) -> str:
        """``text`` with each slot's word or number back (what ``hide`` hid; "o2 box" -> "orange box")."""
        words = {slot.split(" ")[0]: _split(key)[0] if " " in slot else key for key, slot in self.slots.items()}
        words |= {slot: value for value, slot in self.numbers.items()}
        return re.sub(r"(?<!\w)[on]\d+(?!\d)", lambda m: words.get(m.group(0), m.group(0)), text)

    def hide_request(self, request: PlanRequest) -> PlanRequest:
        """The request as the model reads it."""
        return request.model_copy(
            update={
                "instruction": self.hide(request.instruction),
                "admissible_skills": [self.hide(s) for s in request.admissible_skills],
                "admissible_constraints": [self.hide(c) for c in request.admissible_constraints],
                "history": [self._hide_entry(e) for e in request.history],
            }
        )

    def _hide_entry(self, entry: HistoryEntry) -> HistoryEntry:
        return HistoryEntry(
            step=self.hide(entry.step),
            constraints=[self.hide(c) for c in entry.constraints],
            feedback=[Feedback(kind=f.kind, text=self.hide(f.text)) for f in entry.feedback],
        )


@dataclass(frozen=True)
class Hidden:
    """A request as the model reads it, and the way back from its answer to the request's texts."""

    request: PlanRequest
    skills: dict[str, str]
    """Each hidden admissible skill -> the request's own text."""
    phrases: dict[str, str]
    """Each hidden admissible constraint phrase -> the request's own text."""

    @classmethod
    def of(cls, request: PlanRequest) -> "Hidden":
        scoped = task_scope(request)
        hidden = Names.of_request(scoped).hide_request(scoped)
        return cls(
            hidden,
            dict(zip(hidden.admissible_skills, scoped.admissible_skills)),
            dict(zip(hidden.admissible_constraints, scoped.admissible_constraints)),
        )

    def skill(self, hidden: str) -> str:
        """The admissible skill (or ``Done``, which names no object) the model's step stands for."""
        return self.skills.get(hidden, hidden)

    def constraints(self, hidden: list[str]) -> list[str]:
        return [self.phrases[c] for c in hidden]


def task_scope(request: PlanRequest) -> PlanRequest:
    """The request without the admissible skills and constraints that name a scene object the task
    does not (the tabletop's extra blocks, the room's other foods and boxes). The fine-tuned model
    learnt on the task's own objects (``learned/dataset.py``), none of the five tasks needs another,
    and given two spare blocks it placed one it was not holding. A request whose instruction is no
    canonical goal is left whole."""
    try:
        named = set(parse_goal(request.instruction).objects)
    except GoalError:
        return request
    others = set(request_objects(request)) - named
    if not others:
        return request

    def foreign(objects) -> bool:
        return any(o in others for o in objects if o)

    skills = [s for s in request.admissible_skills if not foreign(_skill_objects(s))]
    phrases = [c for c in request.admissible_constraints if not foreign(_constraint_objects(c))]
    return request.model_copy(update={"admissible_skills": skills, "admissible_constraints": phrases})


def _skill_objects(text: str) -> tuple:
    skill = try_parse_skill(text)
    return () if skill is None else (skill.obj, skill.target)


def _constraint_objects(text: str) -> tuple:
    predicate = try_parse(text)
    return () if predicate is None else tuple(predicate.args)


def request_objects(request: PlanRequest) -> list[str]:
    """The objects the request's skills act on (every object of a session has its pick skill)."""
    out = []
    for text in request.admissible_skills:
        skill = try_parse_skill(text)
        if skill is not None and skill.obj:
            out.append(skill.obj)
    return out


def _value(match: re.Match) -> str:
    return f"{float(match.group(0)):g}"


def _split(obj: str) -> tuple[str, str]:
    """("teal", " block") for "teal block"; (obj, "") for a name of no colour and kind."""
    for kind in _KINDS:
        if obj.endswith(kind) and len(obj) > len(kind):
            return obj[: -len(kind)], kind
    return obj, ""


@lru_cache(maxsize=4096)
def _pattern(keys: tuple[str, ...]) -> re.Pattern:
    """One alternation of ``keys``, the longest first (so "green apple" is hidden before "green")."""
    ordered = sorted(keys, key=len, reverse=True)
    return re.compile(r"\b(?:" + "|".join(map(re.escape, ordered)) + r")\b", re.IGNORECASE)
