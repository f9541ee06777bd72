"""Paraphrase-tolerant rules: a free-form instruction → the goal it states in a scene.

The ``symbolic`` backend grounds with these, and the language-model backends fall back to them
(docs/design.md "Grounding an instruction"). They read what the instruction names (the scene's
objects, by full name or by colour, in order: ``language.goals.mentions``), which task those
objects belong to, and, for a stack, the order: "in the order of A, B, C" and a bare list
("stack blue red green") are bottom first, as the canonical wording is; "A at the bottom, then B,
then C on top" and "from top to bottom: C, B, A" say it with position words; "put B on A, then C
on B" with relations, which must form one tower. An instruction that leaves the order open, names
objects of different tasks or none, or contradicts itself raises :class:`GoalError` with the
reason. Whatever the rules answer still passes ``language.goals.check_grounding``.
"""

import re

from language.goals import FOODS, Goal, GoalError, Mention, check_goal, goal_of, mentions, parse_goal
from language.scenes import PLACE_A, PLACE_B, SceneVocabulary, scene_vocabulary

_POLITE_HEAD = re.compile(
    r"^(?:please|kindly|now|ok(?:ay)?|robot|could you|can you|would you|will you|i want you to|"
    r"i'd like you to|i would like you to|go ahead and|try to)\b[\s,]*"
)
_POLITE_TAIL = re.compile(r"[\s,]*\b(?:please|thanks|thank you|now|for me|if you can|if you could)$")
_TRIM = " \t\n.!?,;:\"'"
_DISTANCE = re.compile(r"(?P<d>\d+(?:\.\d+)?)\s*(?:m|meters?|metres?)\b")
_ANY_ORDER = re.compile(r"\b(?:any|whatever|random|some|arbitrary)\s+order\b|\border\s+(?:does not|doesn't) matter\b")
_TOP_DOWN = re.compile(r"\btop\s+(?:to|down\s+to)\s+(?:the\s+)?bottom\b|\btop\s+down\b")
_BOTTOM_UP = re.compile(r"\bbottom\s+(?:to|up\s+to)\s+(?:the\s+)?top\b|\bbottom\s+up\b")
_ABOVE = re.compile(
    r"^(?:which|that)?\s*(?:is|goes|sits|stands|should be|must be|to be)?\s*(?:placed|stacked|put|set)?\s*"
    r"(?:on top of|on|onto|above|over|upon|atop)$"
)
_BELOW = re.compile(
    r"^(?:which|that)?\s*(?:is|goes|sits|stands|should be|must be|to be)?\s*(?:placed|put|set)?\s*"
    r"(?:under|below|beneath|underneath)$"
)
_CLAUSES = re.compile(r",|;|\bthen\b|\band\b|\bwith\b")
_MARKERS = {
    "bottom": re.compile(r"\b(?:bottom|base|lowest|first|underneath all)\b"),
    "top": re.compile(r"\b(?:top|last|highest|uppermost|up top)\b"),
    "middle": re.compile(r"\b(?:middle|between|centre|center)\b"),
}
_STACK_WORDS = re.compile(r"\b(?:stack|stacks|stacked|tower|pile|order|on top|bottom|top)\b")


def clean(instruction: str) -> str:
    """Lower case, single spaces, no politeness or end punctuation ("..., please." → "...")."""
    text = re.sub(r"\s+", " ", instruction.lower()).strip(_TRIM)
    while True:
        stripped = _POLITE_TAIL.sub("", _POLITE_HEAD.sub("", text)).strip(_TRIM)
        if stripped == text:
            return text
        text = stripped


def _kind(name: str) -> str:
    if name.endswith(" block"):
        return "block"
    if name.endswith(" box"):
        return "box"
    return "food" if name in FOODS else "other"


def _distinct(found: list[Mention]) -> list[str]:
    return list(dict.fromkeys(m.name for m in found))


def ground_by_rules(instruction: str, vocabulary: SceneVocabulary) -> Goal:
    """The goal ``instruction`` states in ``vocabulary``'s scene; raises :class:`GoalError`."""
    text = clean(instruction)
    if not text:
        raise GoalError("the instruction is empty")
    try:
        goal = parse_goal(text)
    except GoalError:
        return _ground_free_form(text, vocabulary)
    try:  # canonical wording, naming objects its task's scene can have
        check_goal(goal, scene_vocabulary(goal.scene))
        return goal
    except GoalError as canonical_error:  # 'move the yellow one from place A to place B': the rules read it
        try:
            return _ground_free_form(text, vocabulary)
        except GoalError:
            raise canonical_error from None


def _ground_free_form(text: str, vocabulary: SceneVocabulary) -> Goal:
    found = mentions(text, vocabulary)
    unknown = [m.name for m in found if not m.known]
    if unknown:
        raise GoalError(
            f"the {vocabulary.scene} scene has no {unknown[0]}; its objects: {', '.join(vocabulary.objects)}"
        )
    kinds = {_kind(m.name) for m in found} - {"other"}
    if re.search(r"\bfinish\b", text) or (not found and _DISTANCE.search(text)):
        return _obstacle(text)
    if re.search(r"\bbox(?:es)?\b", text):
        kinds.add("box")
    if re.search(r"\bplate\b", text):
        kinds.add("food")
    if len(kinds) > 1:
        raise GoalError(f"the instruction names objects of different tasks ({', '.join(_distinct(found))})")
    if kinds == {"box"}:
        return _move_box(text, [m for m in found if _kind(m.name) == "box"])
    if kinds == {"food"}:
        return _foods(text, [m for m in found if _kind(m.name) == "food"])
    blocks = [m for m in found if _kind(m.name) == "block"]
    if re.search(r"\bfixture\b", text):
        return _pick_place(blocks)
    if blocks or re.search(r"\bblocks?\b", text):
        return goal_of("stack_in_order", tuple(_stack_order(text, blocks)))
    raise GoalError(
        "the instruction names no task of the scene: stack blocks in an order, put a block in the fixture, reach "
        "the finish line N m ahead, move a box from place A to place B, or put foods on the plate"
    )


def _obstacle(text: str) -> Goal:
    m = _DISTANCE.search(text)
    if m is None:
        raise GoalError("the instruction says not how far the finish line is (e.g. '12 m ahead')")
    return goal_of("obstacle_avoidance", distance_m=float(m.group("d")))


def _move_box(text: str, boxes: list[Mention]) -> Goal:
    names = _distinct(boxes)
    if not names:
        m = re.search(r"\b(\w+)\s+box\b", text)
        names = [f"{m.group(1)} box"] if m else []
    if len(names) != 1:
        raise GoalError(f"move box takes one box, and the instruction names {len(names) or 'none'}")
    source = re.search(r"\bfrom\s+(?:the\s+)?place\s+([ab])\b", text)
    target = re.search(r"\b(?:to|onto|on|into|at)\s+(?:the\s+)?place\s+([ab])\b", text)
    if target is None:
        raise GoalError("the instruction says not where the box goes (place B)")
    dst = f"place {target.group(1)}"
    src = f"place {source.group(1)}" if source else (PLACE_A if dst == PLACE_B else PLACE_B)
    return goal_of("move_box", (names[0],), source=src, target=dst)


def _foods(text: str, foods: list[Mention]) -> Goal:
    names = _distinct(foods)
    if not names:
        raise GoalError("the instruction names no food for the plate")
    if not re.search(r"\bplate\b", text):
        raise GoalError("the instruction says not where the foods go (the plate)")
    return goal_of("prepare_food", tuple(names))


def _pick_place(blocks: list[Mention]) -> Goal:
    names = _distinct(blocks)
    if len(names) != 1:
        raise GoalError(
            f"pick-and-place puts one block in the fixture, and the instruction names {len(names) or 'none'}"
        )
    return goal_of("pick_place", (names[0],))


def _spaced(text: str) -> str:
    """``text`` as :func:`language.goals.mentions` reads it: a mention's ``start`` indexes it."""
    return f" {re.sub(r'[^a-z0-9]', ' ', text)} "


def _between(spaced: str, a: Mention, b: Mention) -> str:
    """The words between two mentions, without articles ('is on top of')."""
    gap = spaced[_end_of(spaced, a) : b.start]
    gap = re.sub(r"\b(?:the|a|an|block|blocks|one)\b", " ", gap)
    return re.sub(r"\s+", " ", gap).strip()


def _end_of(spaced: str, m: Mention) -> int:
    """Where mention ``m`` ends (its full name, plural or not, or its colour alone)."""
    for phrase in (m.name + "s", m.name, m.name.rpartition(" ")[0]):
        if phrase and spaced.startswith(f" {phrase} ", m.start):
            return m.start + 1 + len(phrase)
    return m.start


def _stack_order(text: str, blocks: list[Mention]) -> list[str]:
    """The blocks bottom first, from relations, position words or the order they are listed in."""
    if _ANY_ORDER.search(text):
        raise GoalError("the instruction leaves the order of the stack open; say which block goes at the bottom")
    names = _distinct(blocks)
    if not names:
        raise GoalError("the instruction names no blocks to stack")
    spaced = _spaced(text)
    above: list[tuple[str, str]] = []  # (upper, lower)
    for a, b in zip(blocks, blocks[1:]):
        gap = _between(spaced, a, b)
        if _ABOVE.match(gap):
            above.append((a.name, b.name))
        elif _BELOW.match(gap):
            above.append((b.name, a.name))
    if above:
        return _tower(above, names)
    if not _STACK_WORDS.search(text) and len(names) > 1:
        raise GoalError("the instruction names blocks but no order to stack them in")
    if _TOP_DOWN.search(text):
        return names[::-1]
    if _BOTTOM_UP.search(text):
        return names
    return _by_position_words(text, blocks, names)


def _tower(above: list[tuple[str, str]], names: list[str]) -> list[str]:
    """Relations 'X on Y' → one tower bottom first; anything else is an ambiguous order."""
    upper_of: dict[str, str] = {}
    lower_of: dict[str, str] = {}
    for upper, lower in above:
        if upper == lower or upper_of.get(lower, upper) != upper or lower_of.get(upper, lower) != lower:
            raise GoalError("the order is ambiguous: two blocks are put on one block, or one block on two")
        upper_of[lower], lower_of[upper] = upper, lower
    bottoms = [n for n in names if n in upper_of and n not in lower_of]
    loose = [n for n in names if n not in upper_of and n not in lower_of]
    if len(bottoms) != 1 or loose:
        raise GoalError(f"the order is ambiguous: the relations do not make one tower of {', '.join(names)}")
    order = [bottoms[0]]
    while order[-1] in upper_of:
        order.append(upper_of[order[-1]])
        if len(order) > len(names):
            raise GoalError("the order is ambiguous: the relations go round in a circle")
    if len(order) != len(names):
        raise GoalError(f"the order is ambiguous: the relations do not make one tower of {', '.join(names)}")
    return order


def _by_position_words(text: str, blocks: list[Mention], names: list[str]) -> list[str]:
    """'blue at the bottom, then red, then green on top' → the listed order; the reverse when the
    first named is on top; no position words → as listed (bottom first, as the canonical wording)."""
    spaced = f" {text} "  # as long as the mentions' text, with its punctuation
    marked: dict[str, str] = {}
    bounds = [0, *(m.end() for m in _CLAUSES.finditer(spaced)), len(spaced)]
    for lo, hi in zip(bounds, bounds[1:]):
        clause = spaced[lo:hi]
        inside = [m.name for m in blocks if lo <= m.start < hi]
        words = [w for w, pattern in _MARKERS.items() if pattern.search(clause)]
        if len(set(inside)) == 1 and len(words) == 1:
            if marked.get(inside[0], words[0]) != words[0]:
                raise GoalError(
                    f"the order is ambiguous: the {inside[0]} is put at the {marked[inside[0]]} and the {words[0]}"
                )
            marked[inside[0]] = words[0]
    if not marked:
        return names
    slots = {"bottom": 0, "top": len(names) - 1, "middle": 1 if len(names) == 3 else None}
    placed = {name: slots[word] for name, word in marked.items()}
    if len(names) - len(placed) <= 1 and None not in placed.values() and len(set(placed.values())) == len(placed):
        free = [i for i in range(len(names)) if i not in placed.values()]
        placed.update({n: free[0] for n in names if n not in placed})
        return sorted(names, key=placed.__getitem__)  # every block's place is named (one may be left over)

    def fits(order: list[str]) -> bool:
        last = len(order) - 1
        wanted = {"bottom": lambda i: i == 0, "top": lambda i: i == last, "middle": lambda i: 0 < i < last}
        return all(wanted[word](order.index(name)) for name, word in marked.items())

    up, down = fits(names), fits(names[::-1])
    if up and not down:
        return names
    if down and not up:
        return names[::-1]
    if up and down:
        return names
    raise GoalError(f"the order is ambiguous: the position words do not fit one tower of {', '.join(names)}")
