"""The constraint and skill language shared by the sim, planner, detector and orchestrator.

Constraints are the texts the LLM writes after ``[Constraint: ...]`` (paper 4.2, D.2, Table 10):
"The robot is holding red block", "the red block is on the blue block", "red block on blue block",
"The robot is not holding meat", "no obstacle in the front", lists joined by commas. This module
parses them into predicates (which the sim evaluates against ground truth), renders the yes/no
question the VLM is asked ("Is the {constraint}?", Table 10), and says which constraint a skill
is itself meant to end (a place releases the block it held).

Everything here is pure text processing, so every service agrees on what a constraint means.
"""

import re
from dataclasses import dataclass
from typing import Literal

PredicateName = Literal["holding", "on", "in", "near", "obstacle_ahead"]
SkillVerb = Literal["pick", "place", "go_to", "go_forward", "turn", "stand_still", "done"]

# "place A" / "place B" are names (room scene), so an "a" right after "place" is no article.
_ARTICLES = re.compile(r"(?:\bthe\b|(?<!place )\b(?:a|an)\b)\s*", re.IGNORECASE)
_SPACES = re.compile(r"\s+")


class ConstraintParseError(ValueError):
    """A constraint text that maps onto no predicate; says which text and why."""

    def __init__(self, text: str, reason: str) -> None:
        super().__init__(f"cannot parse constraint {text!r}: {reason}")
        self.text = text
        self.reason = reason


class SkillParseError(ValueError):
    def __init__(self, text: str, reason: str) -> None:
        super().__init__(f"cannot parse skill {text!r}: {reason}")
        self.text = text
        self.reason = reason


def normalize_name(text: str) -> str:
    """'The Red Block ' → 'red block': lower case, articles dropped, single spaces."""
    text = _ARTICLES.sub("", text.strip().lower())
    return _SPACES.sub(" ", text).strip(" .")


@dataclass(frozen=True)
class Predicate:
    """A ground-truth predicate, possibly negated: holding(red block), ¬on(red block, blue block)."""

    name: PredicateName
    args: tuple[str, ...]
    negated: bool = False

    def positive(self) -> "Predicate":
        return Predicate(self.name, self.args, False)

    def __str__(self) -> str:
        core = f"{self.name}({', '.join(self.args)})"
        return f"not {core}" if self.negated else core


# ---------------------------------------------------------------------------------------------
# Constraint texts → predicates

_HOLD_PATTERNS = [
    # "robot is holding X", "robot holds X", "{agent} hold X", "humanoid is holding X"
    re.compile(
        r"^(?:robot|agent|humanoid|\{agent\}|arm|gripper)?\s*(?:is\s+)?(?P<neg>not\s+|n't\s+)?(?:holding|holds|hold|carrying|carries|carry)\s+(?P<x>.+)$"
    ),
    re.compile(
        r"^(?:robot|agent|humanoid|\{agent\}|arm|gripper)\s+(?:does|is)\s*(?P<neg>not\s+|n't\s+)(?:hold|holding|carry|carrying)\s+(?P<x>.+)$"
    ),
]
_RELATION = re.compile(
    r"^(?P<x>.+?)\s+(?:is\s+|are\s+)?(?P<neg>not\s+)?(?P<rel>on top of|on|onto|in|inside|into)\s+(?P<y>.+)$"
)
_NEAR = re.compile(r"^(?:robot|agent|humanoid)\s+(?:is\s+)?(?P<neg>not\s+)?(?:near|close to|next to|at)\s+(?P<x>.+)$")
_OBSTACLE_FREE = re.compile(
    r"^(?:there\s+is\s+|there's\s+)?no\s+obstacles?\s+(?:is\s+)?(?:in\s+)?(?:front|ahead)(?:\s+of\s+(?:robot|you|agent))?$"
)
_OBSTACLE = re.compile(
    r"^(?:there\s+is\s+|there's\s+)?(?:an?\s+|any\s+)?obstacles?\s+(?:is\s+)?(?:in\s+)?(?:front|ahead)(?:\s+of\s+(?:robot|you|agent))?$"
)


def parse_constraint(text: str) -> Predicate:
    """One constraint text → one predicate; raises :class:`ConstraintParseError`."""
    clause = normalize_name(text)
    if not clause:
        raise ConstraintParseError(text, "empty constraint")
    if _OBSTACLE_FREE.match(clause):
        return Predicate("obstacle_ahead", (), negated=True)
    if _OBSTACLE.match(clause):
        return Predicate("obstacle_ahead", (), negated=False)
    for pattern in _HOLD_PATTERNS:
        m = pattern.match(clause)
        if m:
            obj = m.group("x").strip()
            _check_object(text, obj)
            return Predicate("holding", (obj,), negated=bool(m.group("neg")))
    m = _NEAR.match(clause)
    if m:
        obj = m.group("x").strip()
        _check_object(text, obj)
        return Predicate("near", (obj,), negated=bool(m.group("neg")))
    m = _RELATION.match(clause)
    if m:
        x, y = m.group("x").strip(), m.group("y").strip()
        _check_object(text, x)
        _check_object(text, y)
        rel = "in" if m.group("rel") in ("in", "inside", "into") else "on"
        return Predicate(rel, (x, y), negated=bool(m.group("neg")))
    raise ConstraintParseError(
        text,
        "expected 'the robot is [not] holding X', 'X is [not] on|in Y', 'the robot is near X' "
        "or 'no obstacle in the front'",
    )


def display_name(name: str) -> str:
    """'place b' → 'place B' for texts meant for people and LLMs; other names stay lower case."""
    words = name.split()
    if len(words) == 2 and words[0] == "place" and len(words[1]) == 1:
        return f"place {words[1].upper()}"
    return name


def _with_article(name: str) -> str:
    return display_name(name) if name.startswith("place ") else f"the {name}"


def _check_object(text: str, obj: str) -> None:
    words = obj.split()
    if not words or len(words) > 4:
        raise ConstraintParseError(text, f"{obj!r} is not an object name")
    if words[0] in {"pick", "put", "go", "turn"} or (
        words[0] == "place" and not (len(words) == 2 and len(words[1]) == 1)
    ):
        raise ConstraintParseError(text, f"{obj!r} reads as a skill, not an object")
    if any(w in {"is", "not", "on", "in", "holding", "robot"} for w in words):
        raise ConstraintParseError(text, f"{obj!r} is not an object name (two clauses run together?)")


def split_constraints(text: str) -> list[str]:
    """'The robot is holding green block, the red block is on the blue block' → two texts.

    Commas separate constraints (D.2); an empty text or 'none' is no constraint.
    """
    parts = [p.strip() for p in text.split(",")]
    return [p for p in parts if p and normalize_name(p) not in {"", "none", "nothing"}]


def parse_constraints(texts: list[str] | str) -> list[tuple[str, Predicate]]:
    """Texts (or one comma-joined text) → (text, predicate) pairs; raises on the first bad one."""
    items = split_constraints(texts) if isinstance(texts, str) else [t for raw in texts for t in split_constraints(raw)]
    return [(t, parse_constraint(t)) for t in items]


# ---------------------------------------------------------------------------------------------
# Predicates → canonical texts and VLM questions


def render_constraint(p: Predicate) -> str:
    """The paper's phrasing: 'The robot is holding red block', 'The red block is on the blue block'."""
    neg = "not " if p.negated else ""
    if p.name == "holding":
        return f"The robot is {neg}holding {display_name(p.args[0])}"
    if p.name in ("on", "in"):
        return f"The {p.args[0]} is {neg}{p.name} {_with_article(p.args[1])}"
    if p.name == "near":
        return f"The robot is {neg}near {_with_article(p.args[0])}"
    if p.name == "obstacle_ahead":
        return "There is an obstacle in the front" if not p.negated else "no obstacle in the front"
    raise ValueError(p.name)


def scene_text(facts: list[Predicate]) -> str:
    """A scene description (Inner Monologue's descriptor, 5.1): the facts in the constraints'
    phrasing, comma-separated, or "nothing of note"."""
    return ", ".join(render_constraint(p) for p in facts) if facts else "nothing of note"


def question_for(p: Predicate) -> str:
    """The positive yes/no question (Table 10: 'Is the {constraint}?'); negation is applied to the answer.

    'no obstacle in the front' asks 'Is there any obstacle in the front?' and is satisfied by 'no'.
    """
    if p.name == "holding":
        body = f"Is the robot holding {_with_article(p.args[0])}?"
    elif p.name in ("on", "in"):
        body = f"Is the {p.args[0]} {p.name} {_with_article(p.args[1])}?"
    elif p.name == "near":
        body = f"Is the robot near {_with_article(p.args[0])}?"
    elif p.name == "obstacle_ahead":
        body = "Is there any obstacle in the front?"
    else:
        raise ValueError(p.name)
    return f"Question: {body} Answer:"


def satisfied_from_answer(p: Predicate, answer_yes: bool) -> bool:
    """The VLM answered the positive question; a negated constraint holds when it says no."""
    return answer_yes != p.negated


# ---------------------------------------------------------------------------------------------
# Skills


@dataclass(frozen=True)
class Skill:
    verb: SkillVerb
    obj: str | None = None
    target: str | None = None
    distance_m: float | None = None
    direction: Literal["left", "right"] | None = None


_PICK = re.compile(r"^pick(?:\s+up)?\s+(?P<x>.+?)(?:\s+up)?$")
_PLACE = re.compile(r"^(?:place|put|put down|set)\s+(?P<x>.+?)\s+(?:on top of|onto|on|in|into|inside)\s+(?P<y>.+)$")
_GO_TO = re.compile(r"^(?:go|walk|move)\s+to\s+(?P<x>.+)$")
_FORWARD = re.compile(r"^(?:go|walk|move)\s+forward(?:\s+(?P<d>\d+(?:\.\d+)?)\s*(?:m|meters?|metres?))?$")
_TURN = re.compile(r"^turn\s+(?P<dir>left|right)$")


def parse_skill(text: str) -> Skill:
    s = normalize_name(text)
    if s in ("done", "finish", "finished"):
        return Skill("done")
    if s in ("stand still", "stop", "wait"):
        return Skill("stand_still")
    if m := _TURN.match(s):
        return Skill("turn", direction=m.group("dir"))  # type: ignore[arg-type]
    if m := _FORWARD.match(s):
        return Skill("go_forward", distance_m=float(m.group("d")) if m.group("d") else None)
    if m := _GO_TO.match(s):
        return Skill("go_to", target=m.group("x"))
    if m := _PLACE.match(s):
        return Skill("place", obj=m.group("x"), target=m.group("y"))
    if m := _PICK.match(s):
        return Skill("pick", obj=m.group("x"))
    raise SkillParseError(
        text, "expected pick X, place|put X on|in Y, go to X, go forward [N m], turn left|right, stand still or done"
    )


def ended_by_own_effect(skill: Skill, p: Predicate, event_kind: str, event_object: str | None) -> bool:
    """Does the running skill's intended effect (a 'grasped'/'released' sim event) end this constraint?

    docs/design.md "One episode": a constraint that the running skill itself is meant to end must not
    raise a violation when the skill ends it. A place that releases the block ends 'holding(block)';
    a pick that grasps a block ends 'on(block, *)' and 'in(block, *)'. A random drop is a
    'drop' event, never one of these, so it is always detected.
    """
    if p.negated:
        return False
    if event_kind == "released" and skill.verb == "place" and p.name == "holding":
        return p.args[0] == (event_object or skill.obj)
    if event_kind == "grasped" and skill.verb == "pick" and p.name in ("on", "in"):
        return p.args[0] == (event_object or skill.obj)
    return False
