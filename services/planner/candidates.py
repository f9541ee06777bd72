"""The canonical instructions a scene's objects allow: what a language model grounds into.

A language-model backend grounds a free-form instruction by constrained decoding over these
candidates (docs/design.md "Grounding an instruction"): they are the only goals its answer may be,
built from the scene's vocabulary per task family, each in the canonical wording that
``language.goals.parse_goal`` reads back. A trie over their tokens shares the common prefixes
("Stack blocks in the order of ..."). Stacks are ordered picks of 2-4 blocks, so ``among``
(usually the objects the instruction mentions, ``language.goals.mentions``) keeps the set small.
"""

from collections.abc import Iterable, Iterator
from itertools import permutations

from language.goals import FINISH_RANGE_M, FOODS, OBJECT_COUNTS, Goal, canonical_instruction, goal_of
from language.scenes import SceneVocabulary
from schemas.tasks import SCENE_OF_TASK


def candidate_goals(
    vocabulary: SceneVocabulary,
    *,
    families: Iterable[str] | None = None,
    among: Iterable[str] | None = None,
    distances_m: Iterable[float] = (),
) -> Iterator[Goal]:
    """Every goal of ``families`` (default: the scene's) over the scene's objects (or those ``among``
    them); the obstacle course's finish line at each whole metre of its range and ``distances_m``."""
    wanted = [f for f in (families or SCENE_OF_TASK) if SCENE_OF_TASK[f] == vocabulary.scene]
    allowed = set(among) if among is not None else None
    objects = [o for o in vocabulary.objects if allowed is None or o in allowed]
    blocks = [o for o in objects if o.endswith(" block")]
    for family in wanted:
        if family == "obstacle_avoidance":
            low, high = FINISH_RANGE_M
            metres = sorted({float(d) for d in range(int(low), int(high) + 1)} | {float(d) for d in distances_m})
            yield from (goal_of(family, distance_m=d) for d in metres if low <= d <= high)
        elif family == "pick_place":
            yield from (goal_of(family, (b,)) for b in blocks)
        elif family == "move_box":
            yield from (goal_of(family, (o,)) for o in objects if o.endswith(" box"))
        else:
            pool = blocks if family == "stack_in_order" else [o for o in objects if o in FOODS]
            low, high = OBJECT_COUNTS[family]
            for k in range(low, min(high, len(pool)) + 1):
                yield from (goal_of(family, order) for order in permutations(pool, k))


def candidate_instructions(vocabulary: SceneVocabulary, **options) -> Iterator[str]:
    """The canonical instruction of each :func:`candidate_goals` goal (same options)."""
    return (canonical_instruction(goal) for goal in candidate_goals(vocabulary, **options))
