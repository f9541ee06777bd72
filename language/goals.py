"""A task's goal, read from its instruction: the one parser the sim and the planner share.

The canonical instructions are the sim's wording (paper 5.1, 5.2.1, D.2): "Stack blocks in the
order of blue, red, and green" (first = bottom), "Pick the red block and place it in the
fixture", "Reach the finish line which is 15m in front of you", "Move the red box from place A to
place B", "Put the apple, banana and lemon on the plate". :func:`parse_goal` reads them (and the
few spellings the sim has always accepted); :func:`canonical_instruction` writes them;
:func:`check_goal` says whether a scene can hold the goal and :func:`check_mentions` whether an
instruction names anything the goal leaves out. Free-form instructions are the planner's to ground
(``POST /v1/ground``); whatever grounds one, the result passes through these checks
(docs/design.md "Grounding an instruction").
"""

import re
from dataclasses import dataclass

from language import display_name
from language.scenes import (
    BLOCK_COLOURS,
    FIXTURE,
    PLACE_A,
    PLACE_B,
    PLATE,
    TRAINING_FOODS,
    UNSEEN_FOODS,
    SceneVocabulary,
)
from schemas.planner import GroundedGoal
from schemas.tasks import SCENE_OF_TASK

FOODS = frozenset(TRAINING_FOODS + UNSEEN_FOODS)
OBJECT_COUNTS = {"stack_in_order": (2, 4), "pick_place": (1, 1), "move_box": (1, 1), "prepare_food": (1, 5)}
FINISH_RANGE_M = (1.0, 30.0)  # TaskParams.finish_distance_m's range

# Words that name a colour or a food, so that an instruction naming one the scene lacks (violet,
# grape) is refused instead of silently ignored. The scenes' own names come first (scene_vocabulary).
COLOUR_WORDS = frozenset(
    BLOCK_COLOURS
    + (
        "violet", "indigo", "white", "black", "silver", "grey", "turquoise", "crimson", "scarlet", "amber",
        "khaki", "lavender", "tan", "ivory", "aqua", "coral", "mint", "azure", "cream", "rose", "ruby",
        "emerald", "sapphire", "bronze", "copper", "mauve", "lilac", "peach", "salmon", "golden",
    )
)  # fmt: skip
FOOD_WORDS = frozenset(
    (
        "grape", "grapes", "cherry", "cherries", "bread", "cheese", "egg", "eggs", "tomato", "potato", "onion",
        "mango", "kiwi", "watermelon", "melon", "pineapple", "cucumber", "broccoli", "lettuce", "sausage", "cake",
        "cookie", "donut", "sandwich", "burger", "rice", "noodles", "avocado", "plum", "apricot", "blueberry",
        "raspberry", "grapefruit", "coconut", "steak", "bacon", "ham", "pepper", "garlic", "mushroom", "apples",
        "bananas", "lemons", "strawberries", "oranges", "pears", "peaches", "carrots",
    )
)  # fmt: skip

_STACK = re.compile(r"^stack\s+(?:the\s+)?blocks?\s+in\s+(?:the\s+)?order\s+(?:of\s+)?(?P<list>.+?)\.?$")
_PICK_PLACE = re.compile(
    r"^pick\s+(?:up\s+)?(?:the\s+)?(?P<obj>.+?)\s+and\s+(?:place|put)\s+it\s+(?P<rel>in|into|inside|on|onto)\s+"
    r"(?:the\s+)?(?P<target>.+?)\.?$"
)
_PLACE_IN_FIXTURE = re.compile(
    r"^(?:place|put)\s+(?:the\s+)?(?P<obj>\w+\s+block)\s+(?:in|into|inside)\s+(?:the\s+)?fixture\.?$"
)
_FINISH = re.compile(
    r"^reach\s+(?:the\s+)?finish\s+line,?\s+(?:which\s+is\s+|that\s+is\s+)?(?P<d>\d+(?:\.\d+)?)\s*"
    r"(?:m|meters?|metres?)\s+(?:in\s+front\s+of\s+you|ahead)\.?$"
)
_MOVE = re.compile(r"^move\s+(?:the\s+)?(?P<obj>.+?)\s+from\s+(?P<src>place\s+\w)\s+to\s+(?P<dst>place\s+\w)\.?$")
_FOODS = re.compile(
    r"^(?:put|place|collect|bring)\s+(?:the\s+)?(?P<list>.+?)\s+(?:on|onto|in|into)\s+(?:the\s+)?plate\.?$"
)
_LIST = re.compile(r"\s*,\s*(?:and\s+)?|\s+and\s+")
_ARTICLE = re.compile(r"^(?:the|an?)\s+")
_NON_WORD = re.compile(r"[^a-z0-9]")


class GoalError(ValueError):
    """An instruction that grounds to no goal the scene can hold; ``reason`` says why (field 'instruction')."""

    field = "instruction"

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass(frozen=True)
class Goal:
    """A task's structured goal: the family, its scene, the objects in order (a stack bottom first),
    where they go (``target``), where from (``source``, move box) and how far (obstacle course)."""

    family: str
    scene: str
    objects: tuple[str, ...] = ()
    target: str | None = None
    source: str | None = None
    distance_m: float | None = None

    @property
    def relation(self) -> str:
        """How the objects end up at the target: 'in' the fixture, 'on' anything else."""
        return "in" if self.target == FIXTURE else "on"


def to_wire(goal: Goal) -> GroundedGoal:
    """The goal as the wire contract carries it (``GroundResponse``, ``PlanResponse``, the task record)."""
    return GroundedGoal(
        family=goal.family,
        scene=goal.scene,
        objects=list(goal.objects),
        target=goal.target,
        source=goal.source,
        distance_m=goal.distance_m,
    )


def from_wire(goal: GroundedGoal) -> Goal:
    return Goal(goal.family, goal.scene, tuple(goal.objects), goal.target, goal.source, goal.distance_m)


def goal_of(family: str, objects: tuple[str, ...] = (), **fields) -> Goal:
    """A goal of ``family`` in its scene, with the family's fixed places filled in."""
    defaults = {
        "pick_place": {"target": FIXTURE},
        "prepare_food": {"target": PLATE},
        "move_box": {"target": PLACE_B, "source": PLACE_A},
    }.get(family, {})
    return Goal(family, SCENE_OF_TASK[family], tuple(objects), **{**defaults, **fields})


def _items(text: str) -> list[str]:
    return [_ARTICLE.sub("", p.strip()) for p in _LIST.split(text.strip()) if p.strip()]


def parse_goal(instruction: str) -> Goal:
    """A canonical instruction → its goal; raises :class:`GoalError` for any other wording."""
    text = re.sub(r"\s+", " ", instruction.strip().lower())
    if m := _STACK.match(text):
        colours = [c.removesuffix(" blocks").removesuffix(" block") for c in _items(m.group("list"))]
        return goal_of("stack_in_order", tuple(f"{c} block" for c in colours))
    if m := _PICK_PLACE.match(text):
        return goal_of("pick_place", (m.group("obj"),), target=m.group("target"))
    if m := _PLACE_IN_FIXTURE.match(text):
        return goal_of("pick_place", (m.group("obj"),))
    if m := _FINISH.match(text):
        return goal_of("obstacle_avoidance", distance_m=float(m.group("d")))
    if m := _MOVE.match(text):
        return goal_of("move_box", (m.group("obj"),), source=m.group("src"), target=m.group("dst"))
    if m := _FOODS.match(text):
        return goal_of("prepare_food", tuple(_items(m.group("list"))))
    raise GoalError(
        f"{instruction!r} is not a canonical instruction: expected 'Stack blocks in the order of A, B, and C', "
        "'Pick the X block and place it in the fixture', 'Reach the finish line which is N m in front of you', "
        "'Move the X box from place A to place B' or 'Put the X, Y and Z on the plate'"
    )


def _listed(names: list[str], comma_before_and: bool) -> str:
    if len(names) == 1:
        return names[0]
    if len(names) == 2:
        return f"{names[0]} and {names[1]}"
    return ", ".join(names[:-1]) + ("," if comma_before_and else "") + f" and {names[-1]}"


def canonical_instruction(goal: Goal) -> str:
    """The sim's wording of ``goal`` (what :func:`parse_goal` reads back to the same goal)."""
    if goal.family == "stack_in_order":
        return "Stack blocks in the order of " + _listed([o.removesuffix(" block") for o in goal.objects], True)
    if goal.family == "pick_place":
        return f"Pick the {goal.objects[0]} and place it {goal.relation} the {goal.target}"
    if goal.family == "obstacle_avoidance":
        return f"Reach the finish line which is {goal.distance_m:g}m in front of you"
    if goal.family == "move_box":
        return f"Move the {goal.objects[0]} from {display_name(goal.source)} to {display_name(goal.target)}"
    if goal.family == "prepare_food":
        return f"Put the {_listed(list(goal.objects), False)} on the {goal.target}"
    raise GoalError(f"unknown task family {goal.family!r}")


def _kind_ok(family: str, obj: str) -> bool:
    if family in ("stack_in_order", "pick_place"):
        return obj.endswith(" block")
    if family == "move_box":
        return obj.endswith(" box")
    return obj in FOODS


_KIND = {"stack_in_order": "a block", "pick_place": "a block", "move_box": "a box", "prepare_food": "a food"}


def check_goal(goal: Goal, vocabulary: SceneVocabulary) -> None:
    """Raise :class:`GoalError` unless a session of ``vocabulary``'s scene can hold ``goal``."""
    if goal.family not in SCENE_OF_TASK:
        raise GoalError(f"unknown task family {goal.family!r}")
    if goal.scene != vocabulary.scene or SCENE_OF_TASK[goal.family] != goal.scene:
        raise GoalError(
            f"{goal.family} is a task of the {SCENE_OF_TASK[goal.family]} scene, not the {vocabulary.scene}"
        )
    if goal.family == "obstacle_avoidance":
        low, high = FINISH_RANGE_M
        if goal.distance_m is None or not low <= goal.distance_m <= high:
            raise GoalError(f"the finish line must be {low:g} to {high:g} m ahead, not {goal.distance_m}")
        return
    for obj in goal.objects:
        if obj not in vocabulary.objects:
            raise GoalError(f"the {vocabulary.scene} scene has no {obj}; its objects: {', '.join(vocabulary.objects)}")
        if not _kind_ok(goal.family, obj):
            raise GoalError(f"{goal.family} takes {_KIND[goal.family]}, and the {obj} is not one")
    if len(set(goal.objects)) != len(goal.objects):
        raise GoalError(f"an object is named twice: {', '.join(goal.objects)}")
    low, high = OBJECT_COUNTS[goal.family]
    if not low <= len(goal.objects) <= high:
        wanted = str(low) if low == high else f"{low} to {high}"
        raise GoalError(f"{goal.family} takes {wanted} objects, not {len(goal.objects)}: {', '.join(goal.objects)}")
    expected = goal_of(goal.family, goal.objects)
    for name in ("target", "source"):
        if getattr(goal, name) not in vocabulary.places and getattr(goal, name) is not None:
            raise GoalError(f"the {vocabulary.scene} scene has no {getattr(goal, name)}")
        if getattr(goal, name) != getattr(expected, name):
            raise GoalError(
                f"{goal.family} has its {name} {display_name(getattr(expected, name) or 'none')}, "
                f"not {display_name(getattr(goal, name) or 'none')}"
            )


@dataclass(frozen=True)
class Mention:
    """A word or name of an instruction that names an object (``known``: one of the scene's)."""

    start: int
    name: str
    known: bool


def mentions(instruction: str, vocabulary: SceneVocabulary) -> list[Mention]:
    """The objects, colours and foods ``instruction`` names, in order: the scene's objects by their
    full names, then by their colour alone ('blue' for the blue block), then any other colour or
    food word (an unknown mention: 'violet'). A mention's ``start`` indexes ``f" {instruction.lower()} "``."""
    text = f" {_NON_WORD.sub(' ', instruction.lower())} "
    found: list[Mention] = []

    def take(phrase: str, name: str, known: bool) -> None:
        nonlocal text
        words = _NON_WORD.sub(" ", phrase.lower()).split()
        if not words:  # a name with no word in it ('', ' '): nothing to find, and no end to finding it
            return
        needle = f" {' '.join(words)} "
        while (at := text.find(needle)) >= 0:
            found.append(Mention(at, name, known))
            text = text[:at] + " " * len(needle) + text[at + len(needle) :]

    if re.search(r" place [ab] ", text):  # boxes go between places: 'the orange one' is the box, not the fruit
        for obj in vocabulary.objects:
            if obj.endswith(" box"):
                take(obj, obj, True)
                take(obj.removesuffix(" box"), obj, True)
    for obj in sorted(vocabulary.objects, key=len, reverse=True):
        take(obj, obj, True)
        take(obj + "s", obj, True)
        take(obj + "es", obj, True)
    for obj in vocabulary.objects:
        colour, _, kind = obj.rpartition(" ")
        if kind in ("block", "box") and colour:
            take(colour, obj, True)
    for word in sorted(COLOUR_WORDS | FOOD_WORDS, key=len, reverse=True):
        take(word, word, False)
    return sorted(found, key=lambda m: m.start)


def check_mentions(instruction: str, goal: Goal, vocabulary: SceneVocabulary) -> None:
    """Raise :class:`GoalError` when ``instruction`` names an object, colour or food the scene
    lacks, or one of the scene's that ``goal`` leaves out (it was grounded to another task)."""
    for m in mentions(instruction, vocabulary):
        if not m.known:
            raise GoalError(
                f"the {vocabulary.scene} scene has no {m.name}; its objects: {', '.join(vocabulary.objects)}"
            )
        if m.name not in goal.objects:
            raise GoalError(
                f"the instruction names the {m.name}, which the goal ({canonical_instruction(goal)}) leaves out"
            )


def check_grounding(instruction: str, goal: Goal, vocabulary: SceneVocabulary, task: str | None = None) -> str:
    """The checks every grounding passes, whoever grounded it: the goal is one the scene can hold,
    of the expected ``task`` family, its canonical instruction parses back to it, and the instruction
    names nothing else. Returns the canonical instruction; raises :class:`GoalError`."""
    if task is not None and goal.family != task:
        raise GoalError(f"the instruction asks for {goal.family}, not {task}")
    check_goal(goal, vocabulary)
    canonical = canonical_instruction(goal)
    if parse_goal(canonical) != goal:
        raise GoalError(f"the goal does not read back from its canonical instruction {canonical!r}")
    check_mentions(instruction, goal, vocabulary)
    return canonical
