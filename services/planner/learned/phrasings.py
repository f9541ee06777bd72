"""Free-form phrasings of each task's goal, and the candidate canonical goals of a scene.

The canonical instruction is the sim's wording of a task (``services/sim/tasks``; a test keeps
the two equal). Every family has templates that say the same goal differently; each template
belongs to one split (``TEMPLATE_SPLITS``), so held-out phrasings are never seen in training.
Rewritings (politeness, case, punctuation) are applied on top, also split.
"""

import itertools
import random
from collections.abc import Callable

from language.goals import OBJECT_COUNTS, canonical_instruction, goal_of

Goal = tuple[str, tuple[str, ...], float | None]
"""(family, ordered objects, distance in m): what an instruction asks for."""


def _listing(names: list[str], joiner: str = "and") -> str:
    if len(names) == 1:
        return names[0]
    if len(names) == 2:
        return f"{names[0]} {joiner} {names[1]}"
    return ", ".join(names[:-1]) + f", {joiner} {names[-1]}"


def canonical(goal: Goal) -> str:
    """The sim's instruction for a goal: 'Stack blocks in the order of blue, red, and green' (the one
    writer of canonical instructions, ``language/goals.py``)."""
    family, objects, distance = goal
    return canonical_instruction(goal_of(family, objects, distance_m=distance))


def _stack(colours: list[str]) -> list[Callable[[], str]]:
    c = colours
    pairs = ", then ".join(f"the {upper} block on the {lower} block" for lower, upper in zip(c, c[1:]))
    middle = ", then ".join(c[1:-1])
    return [
        lambda: f"Stack the blocks so that {c[0]} is at the bottom, then {', then '.join(c[1:-1] + [c[-1]])} on top",
        lambda: f"Put {pairs}",
        lambda: "stack " + " ".join(c),
        lambda: (
            f"Build a tower with {c[0]} at the bottom"
            + (f", {middle} in the middle" if middle else "")
            + f" and {c[-1]} on top"
        ),
        lambda: f"Make a stack: {', '.join(c)}, from bottom to top",
        lambda: f"I want a stack of the {_listing(c)} blocks, {c[0]} lowest and {c[-1]} highest",
        lambda: f"{' on top of '.join(reversed(c))}",
        lambda: f"Pile up the blocks in this order: {', '.join(c)}",
        lambda: f"Place {pairs.replace(' block', '')}",
        lambda: f"Can you stack {_listing(c)} with the {c[0]} one at the base",
        lambda: f"Starting with {c[0]} on the table, stack {', then '.join(c[1:])} on it",
        lambda: (
            f"Order the blocks into a stack, bottom {c[0]}, top {c[-1]}" + (f", {middle} between" if middle else "")
        ),
        # Training only (beyond the twelve): the top named before the middle, and top to bottom,
        # so that the model learns the role words rather than the order of mention.
        lambda: (
            f"Stack them with {c[-1]} on top and {c[0]} at the bottom" + (f", {middle} in between" if middle else "")
        ),
        lambda: f"Tower from top to bottom: {', '.join(reversed(c))}",
        lambda: (
            f"{c[0]} at the bottom, {c[-1]} at the top"
            + (f", {middle} in the middle" if middle else "")
            + ", stack them"
        ),
        lambda: (
            f"The highest block is {c[-1]}, the lowest {c[0]}" + (f", and {middle} sit between them" if middle else "")
        ),
        *_roles(c[0], middle, c[-1]),
    ]


def _roles(bottom: str, middle: str, top: str) -> list[Callable[[], str]]:
    """Training only: the three roles of a stack (base, middle, top) named in short clauses, so that
    where a block goes is read from its role word, never from where the sentence mentions it (a
    held-out "bottom X, top Z, Y between" was read in mention order). Each sentence draws its order
    of mention, its clauses and its opening from a generator seeded by the stack and the sentence's
    number, so no opening and no clause goes with one order (with openings tied to orders, the model
    read an opening as the order: "Order ..." as top to bottom). Some openings are words of ordering
    ("order", "arrange", "sort"), which the canonical instruction ("in the order of") ties to the
    order of mention everywhere else."""
    clauses = {
        "bottom": [
            f"{bottom} lowest",
            f"{bottom} as the base",
            f"base {bottom}",
            f"{bottom} at the foot",
            f"{bottom} on the table",
            f"the bottom one {bottom}",
        ],
        "middle": [
            f"{middle} in the middle",
            f"{middle} in between",
            f"middle {middle}",
            f"{middle} sandwiched between",
            f"{middle} between the two",
            f"the centre {middle}",
        ],
        "top": [
            f"{top} highest",
            f"{top} on top",
            f"uppermost {top}",
            f"{top} at the very top",
            f"{top} up at the top",
            f"the top one {top}",
        ],
    }
    leads = [
        "Stack them: ",
        "Make a tower, ",
        "Build it with ",
        "Tower: ",
        "Blocks, ",
        "Please stack, ",
        "Order the tower so: ",
        "Arrange the blocks, ",
        "Sort them into a stack, ",
        "In order of height, ",
        "Put the blocks in order, ",
        "Stack them in this order, ",
    ]
    joiners = [", ", ", ", "; ", " and "]
    roles = ("bottom", "middle", "top") if middle else ("bottom", "top")

    def sentence(i: int) -> str:
        rng = random.Random(f"roles:{bottom}:{middle}:{top}:{i}")
        order = rng.sample(roles, len(roles))
        return rng.choice(leads) + rng.choice(joiners).join(rng.choice(clauses[role]) for role in order)

    return [lambda i=i: sentence(i) for i in range(12)]


def _pick_place(obj: str) -> list[Callable[[], str]]:
    colour = obj.removesuffix(" block")
    return [
        lambda: f"Put the {obj} in the fixture",
        lambda: f"Place the {colour} one into the fixture",
        lambda: f"pick {colour} put in fixture",
        lambda: f"Move the {obj} into the fixture",
        lambda: f"Grab the {obj} and drop it into the fixture",
        lambda: f"The {obj} belongs in the fixture",
        lambda: f"Pick up the {colour} block and put it into the fixture",
        lambda: f"Get the {colour} cube into the fixture",
        lambda: f"Could you put {colour} in the fixture",
        lambda: f"Fixture: the {obj}",
        lambda: f"Take the {obj} and set it inside the fixture",
        lambda: f"I need the {colour} block placed in the fixture",
    ]


def _finish(distance: float) -> list[Callable[[], str]]:
    d = f"{distance:g}"
    return [
        lambda: f"Walk to the finish line {d} m ahead",
        lambda: f"Go {d} meters forward to the finish line",
        lambda: f"reach finish {d}m",
        lambda: f"The finish line is {d} metres in front of you, get there",
        lambda: f"Get to the finish line, {d}m straight ahead",
        lambda: f"Head for the finish line which lies {d} m ahead of you",
        lambda: f"Make your way to the finish {d} meters away in front",
        lambda: f"Cross the finish line {d} metres ahead",
        lambda: f"Move forward {d}m until you reach the finish line",
        lambda: f"Finish line: {d} m in front. Go",
        lambda: f"Travel {d} meters ahead to the finish line, avoiding obstacles",
        lambda: f"Reach the line {d}m in front of you",
    ]


def _move_box(obj: str) -> list[Callable[[], str]]:
    colour = obj.removesuffix(" box")
    return [
        lambda: f"Bring the {obj} from place A to place B",
        lambda: f"Take the {colour} box to place B",
        lambda: f"move {colour} box to B",
        lambda: f"Carry the {obj} over to place B",
        lambda: f"The {obj} at place A should go to place B",
        lambda: f"Relocate the {colour} box from A to B",
        lambda: f"Pick up the {obj} at place A and put it on place B",
        lambda: f"Get the {colour} box onto place B",
        lambda: f"Could you move the {colour} one from place A to place B",
        lambda: f"Transfer the {obj} to place B",
        lambda: f"Deliver the {obj} to place B",
        lambda: f"{colour} box: place A to place B",
    ]


def _foods(foods: list[str]) -> list[Callable[[], str]]:
    listed = _listing(foods)
    return [
        lambda: f"Place the {listed} on the plate",
        lambda: f"Bring the {listed} to the plate",
        lambda: f"plate: {' '.join(foods)}",
        lambda: f"Collect the {listed} onto the plate",
        lambda: f"Put {listed} on the plate, in that order",
        lambda: f"Serve the {listed} on the plate",
        lambda: f"Get the {listed} and put them on the plate",
        lambda: f"I'd like the {listed} on the plate",
        lambda: f"Move the {listed} onto the plate",
        lambda: f"Load the plate with the {listed}",
        lambda: f"First the {foods[0]}" + "".join(f", then the {f}" for f in foods[1:]) + ", all on the plate",
        lambda: f"Fetch the {listed} for the plate",
    ]


TEMPLATES = {
    "stack_in_order": _stack,
    "pick_place": _pick_place,
    "obstacle_avoidance": _finish,
    "move_box": _move_box,
    "prepare_food": _foods,
}
# Template index -> split: 0-7 train, 8-9 val, 10-11 test (every family has 12); any template
# after the twelfth is for training.
TEMPLATE_SPLITS = ["train"] * 8 + ["val"] * 2 + ["test"] * 2


def template_splits(count: int) -> list[str]:
    return TEMPLATE_SPLITS + ["train"] * (count - len(TEMPLATE_SPLITS))


_REWRITES: list[tuple[str, Callable[[str], str]]] = [
    ("train", lambda s: s),
    ("train", lambda s: s + "."),
    ("train", lambda s: s + ", please"),
    ("train", lambda s: "Please " + s[0].lower() + s[1:]),
    ("train", lambda s: s.lower()),
    ("train", lambda s: "Robot, " + s[0].lower() + s[1:] + "."),
    ("val", lambda s: s.upper()),
    ("val", lambda s: "Could you " + s[0].lower() + s[1:] + "?"),
    ("test", lambda s: s + " please!"),
    ("test", lambda s: "Hey, " + s[0].lower() + s[1:] + ", thanks"),
]


def goal_args(goal: Goal) -> list:
    family, objects, distance = goal
    if family == "stack_in_order":
        return [[o.removesuffix(" block") for o in objects]]
    if family == "obstacle_avoidance":
        return [distance]
    if family == "prepare_food":
        return [list(objects)]
    return [objects[0]]


def phrasings(goal: Goal, split: str, rng: random.Random, count: int) -> list[str]:
    """``count`` phrasings of ``goal`` from the templates and rewritings of ``split`` (the canonical
    instruction is among the training phrasings)."""
    family = goal[0]
    every = TEMPLATES[family](*goal_args(goal))
    templates = [t for t, s in zip(every, template_splits(len(every))) if s == split]
    rewrites = [r for s, r in _REWRITES if s == split]
    base = [t() for t in templates] + ([canonical(goal)] if split == "train" else [])
    return [" ".join(rng.choice(rewrites)(rng.choice(base)).split()) for _ in range(count)]


def candidate_goals(family_objects: dict[str, list[str]], distances: list[float]) -> list[Goal]:
    """Every goal a scene's objects allow, per family: the stack orders of its blocks (as many as a
    stack takes, ``OBJECT_COUNTS``), a pick-place per block, a move per box, the ordered food lists
    (as many as a plate takes), a walk per distance."""
    goals: list[Goal] = []
    blocks = family_objects.get("blocks", [])
    low, high = OBJECT_COUNTS["stack_in_order"]
    for k in range(low, min(high, len(blocks)) + 1):
        goals += [("stack_in_order", order, None) for order in itertools.permutations(blocks, k)]
    goals += [("pick_place", (b,), None) for b in blocks]
    goals += [("move_box", (b,), None) for b in family_objects.get("boxes", [])]
    foods = family_objects.get("foods", [])
    low, high = OBJECT_COUNTS["prepare_food"]
    for k in range(low, min(high, len(foods)) + 1):
        goals += [("prepare_food", order, None) for order in itertools.permutations(foods, k)]
    goals += [("obstacle_avoidance", (), d) for d in distances]
    return goals
