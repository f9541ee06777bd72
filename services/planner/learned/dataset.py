"""``doremi planner dataset``: planning and grounding examples from the symbolic expert.

Planning states: the symbolic planner runs each task family's episodes in ``world.World`` with
disturbances drawn per episode (none, or drops, place noise, collapses, pick failures, obstacles,
false alarms and unreachable objects at random rates) and the feedback of one of the policies
that Tables 1 and 2 run (``_check_style``), and every request it answers is one state,
labelled with its step and constraint set; the states right after a misalignment (a violation, a
detector report, a refused skill, a failed success check) are marked. Grounding examples: free
phrasings of a goal with the scene's candidate canonical goals.

The splits never share an episode seed; ``test`` and ``val`` each have held-out objects (block
colours, box colours, foods; distances for ``test``) that no other split names, ``train`` draws
from many more names than the scenes hold, and each split has its own phrasing templates and rewritings
(``phrasings.TEMPLATE_SPLITS``). Everything is drawn from string-seeded generators and written
sorted, so every machine writes the same bytes; the manifest records each file's SHA-256.
"""

import asyncio
import hashlib
import json
import random
from dataclasses import dataclass, field
from pathlib import Path

from language.goals import COLOUR_WORDS, FOOD_WORDS, OBJECT_COUNTS, parse_goal
from language.goals import FOODS as FOOD_NAMES
from language.goals import Goal as Task
from language.scenes import ROOM_DISTRACTORS
from schemas.planner import HistoryEntry, PlanRequest
from services.planner.backends.symbolic import SymbolicPlanner
from services.planner.config import PlannerSettings
from services.planner.constraint_sets import failed_check, refusal_reason
from services.planner.learned.phrasings import Goal, candidate_goals, canonical, phrasings
from services.planner.learned.world import Disturbances, World
from services.planner.tasks import vocabulary

SPLITS = ("train", "val", "test")
FAMILIES = ("stack_in_order", "pick_place", "move_box", "prepare_food", "obstacle_avoidance")
DEFAULT_DIR = Path(".cache/planner/dataset")

# Objects per split. ``test`` adds its held-out names to the seen ones, and each test goal names at
# least one of them; ``val`` does the same with held-out names of its own, so that choosing a
# checkpoint on validation measures what test measures. ``train`` adds many further names from the
# general colour and food tables (``language.goals``), none of them held out, so that the model
# learns to copy an object's name from the instruction and the history instead of memorising a
# palette (on the seen names alone it answered "green" where the test goal said "cyan").
BLOCKS = ["red", "green", "blue", "yellow", "orange", "brown", "pink"]
HELD_OUT_BLOCKS = ["purple", "cyan", "gray", "teal", "navy"]
VAL_BLOCKS = ["lime", "olive", "magenta"]
BOXES = ["red", "yellow", "orange", "green"]
HELD_OUT_BOXES = ["blue", "purple"]
VAL_BOXES = ["lime"]
FOODS = ["apple", "green apple", "strawberry", "banana", "lemon", "orange"]
HELD_OUT_FOODS = ["carrot", "pear", "corn", "peach"]
VAL_FOODS = ["pumpkin", "shrimp"]
_NOT_TRAINED = set(HELD_OUT_BLOCKS + VAL_BLOCKS + HELD_OUT_BOXES + VAL_BOXES + HELD_OUT_FOODS + VAL_FOODS)
_NOT_TRAINED |= {"grey", "peach"}  # the held-out gray's other spelling; peach is a held-out food
TRAIN_COLOURS = sorted(set(COLOUR_WORDS) - _NOT_TRAINED - set(BLOCKS))
TRAIN_FOODS = sorted({f for f in FOOD_WORDS | FOOD_NAMES if not f.endswith("s")} - _NOT_TRAINED - set(FOODS))
DISTANCES = [8.0, 10.0, 11.0, 13.0, 14.0, 16.0]
HELD_OUT_DISTANCES = [9.0, 12.0, 15.0]


@dataclass(frozen=True)
class Sizes:
    """Episodes per family and grounding examples per split."""

    episodes: dict[str, int]
    grounding: dict[str, int]
    max_steps: int = 40
    train_factor: dict[str, int] = field(
        default_factory=lambda: {"obstacle_avoidance": 6, "move_box": 3, "prepare_food": 2, "stack_in_order": 2}
    )
    """Families with several times the training episodes, for their rare states: an obstacle course
    is a few states long and a turn's step-end check finding the obstacle just passed needs the
    episodes (24 such states at three times; P6, taught periodic re-planning's cut turns from 98
    states, then walked on after the check's "obstacle in the front" too: six times); a box dropped
    on the walk to place B, then put down with nothing held (Inner Monologue's "no" beside a scene
    with the box near place B), came 13 times in 240 episodes, and the adapter answered "Done" to it
    in Table 2. Prepare food's longest episodes hold its rarest states (a grasp that missed unseen
    by periodic re-planning, then a put with nothing held: P3 chose the next food over fetching the
    first again by 0.51 to 0.49). A stack's rarest state is Inner Monologue's after a misplaced
    block knocked the one below off (Table 1's 3 cm noise): holding the top block with the lower two
    free, it goes on the table first; P4, trained with prepare food doubled, placed it on the base
    instead and lost Table 1's seed 20005. Val and test keep one size for every family."""


DEFAULT_SIZES = Sizes(
    episodes={"train": 240, "val": 30, "test": 40}, grounding={"train": 9000, "val": 300, "test": 500}
)
"""9,000 training grounding examples: the committed grounding adapter's one epoch (a planning run
reads ``--max-ground`` of them; the first 3,000 are the rows a 3,000-row build writes)."""


def _pool(split: str, seen: list, held_out: list, val: list, train: list) -> tuple[list, list]:
    """(objects the split may use, objects of which each of its goals must name one)."""
    if split == "test":
        return seen + held_out, held_out
    if split == "val":
        return seen + val, val
    return seen + train, []


def _blocks(split: str) -> tuple[list, list]:
    return _pool(split, BLOCKS, HELD_OUT_BLOCKS, VAL_BLOCKS, TRAIN_COLOURS)


def _boxes(split: str) -> tuple[list, list]:
    return _pool(split, BOXES, HELD_OUT_BOXES, VAL_BOXES, TRAIN_COLOURS)


def _foods(split: str) -> tuple[list, list]:
    return _pool(split, FOODS, HELD_OUT_FOODS, VAL_FOODS, TRAIN_FOODS)


def _distances(split: str) -> tuple[list, list]:
    return _pool(split, DISTANCES, HELD_OUT_DISTANCES, [], [])


def draw_goal(family: str, split: str, rng: random.Random) -> Goal:
    if family in ("stack_in_order", "pick_place"):
        pool, must = _blocks(split)
        low, high = OBJECT_COUNTS[family]
        k = rng.choice([low] + [3] * 3 + list(range(4, high + 1))) if family == "stack_in_order" else 1
        colours = rng.sample(pool, k)
        if must and not set(colours) & set(must):
            colours[rng.randrange(k)] = rng.choice(must)
        return family, tuple(f"{c} block" for c in colours), None
    if family == "move_box":
        pool, must = _boxes(split)
        return family, (f"{rng.choice(must or pool)} box",), None
    if family == "prepare_food":
        pool, must = _foods(split)
        low, high = OBJECT_COUNTS[family]
        foods = rng.sample(pool, rng.choice([*range(low, high + 1), high]))  # Table 2 puts five
        if must and not set(foods) & set(must):
            foods[rng.randrange(len(foods))] = rng.choice(must)
        return family, tuple(foods), None
    pool, must = _distances(split)
    return family, (), rng.choice(must or pool)


def _after_kind(entry: HistoryEntry | None) -> str | None:
    """What misaligned in the last step, if anything: violation, detector, refused or failed_check."""
    if entry is None:
        return None
    for f in entry.feedback:
        if f.kind in ("violation", "detector"):
            return f.kind
        if failed_check(f):
            return "refused" if refusal_reason(f) is not None else "failed_check"
    return None


def _check_style(task: Task, rng: random.Random) -> tuple[str, float]:
    """How a step is checked (``World.check_style``) and, for periodic re-planning, how often the
    re-plan cuts a step off: DoReMi's, the success detector's or Inner Monologue's, and in the room
    also periodic re-planning's; the scene descriptions of the last two the planner reads on its
    state line (the baselines of Tables 1 and 2)."""
    draw = rng.random()
    if draw < 0.3:
        return "success", 0.0
    if draw < 0.45:
        return "monologue", 0.0
    if task.scene == "room" and draw < 0.6:
        return "periodic", round(rng.uniform(0.2, 0.6), 3)
    return "doremi", 0.0


def surroundings(goal: Goal, split: str, rng: random.Random) -> tuple[str, ...]:
    """The objects a sim scene holds beside the goal's, from the split's names: three or four blocks
    on the table in all; the room's six foods (the sim lays out every food of its pool) or two more
    boxes, with its distractors; none of its own on the obstacle course (``World`` then names the
    room's distractors, which a walk never stands near)."""
    family, objects, _ = goal

    def others(names: list[str], count: int) -> list[str]:
        return rng.sample([n for n in names if n not in objects], count)

    if family in ("stack_in_order", "pick_place"):
        pool, _ = _blocks(split)
        return tuple(others([f"{c} block" for c in pool], max(0, rng.randint(3, 4) - len(objects))))
    if family == "prepare_food":
        pool, _ = _foods(split)
        return (*others(pool, max(1, 6 - len(objects))), *ROOM_DISTRACTORS)
    if family == "move_box":
        pool, _ = _boxes(split)
        return (*others([f"{c} box" for c in pool], 2), *ROOM_DISTRACTORS)
    return ()


async def episode(goal: Goal, rng: random.Random, max_steps: int, others: tuple[str, ...] = ()) -> list[dict]:
    planner = SymbolicPlanner(PlannerSettings(backend="symbolic"))
    instruction = canonical(goal)
    task = parse_goal(instruction)
    skills, constraints = vocabulary(task)
    level = 0.0 if rng.random() < 0.1 else rng.uniform(0.6, 1.6)
    world = World(task, rng, Disturbances.draw(rng, level), *_check_style(task, rng), others=others)
    history: list[HistoryEntry] = []
    states = []
    for _ in range(max_steps):
        request = PlanRequest(
            instruction=instruction,
            scene=task.scene,
            admissible_skills=skills,
            admissible_constraints=constraints,
            history=list(history),
        )
        answer = await planner.plan(request)
        after = _after_kind(history[-1] if history else None)
        states.append(
            {
                "family": task.family,
                "after": after,
                "request": request.model_dump(),
                "step": answer.step,
                "constraints": answer.constraints,
            }
        )
        if answer.done:
            break
        feedback = world.step(answer.step, answer.active_constraints, answer.constraints)
        history.append(HistoryEntry(step=answer.step, constraints=answer.constraints, feedback=feedback))
    return states


def scene_candidates(goal: Goal, split: str, rng: random.Random) -> list[str]:
    """The canonical goals of a scene that holds the goal's objects and a few distractors."""
    family, objects, distance = goal
    if family in ("stack_in_order", "pick_place"):
        pool, _ = _blocks(split)
        blocks = [o.removesuffix(" block") for o in objects]
        extra = [c for c in pool if c not in blocks]
        blocks += rng.sample(extra, max(0, min(len(extra), rng.randint(3, 4) - len(blocks))))
        rng.shuffle(blocks)
        found = {"blocks": [f"{b} block" for b in blocks]}
        return [canonical(g) for g in candidate_goals(found, [])]
    boxes_pool, _ = _boxes(split)
    foods_pool, _ = _foods(split)
    dist_pool, _ = _distances(split)
    boxes = [o.removesuffix(" box") for o in objects] if family == "move_box" else []
    boxes += rng.sample([b for b in boxes_pool if b not in boxes], 2 - len(boxes) + rng.randint(0, 1))
    foods = list(objects) if family == "prepare_food" else []
    foods += rng.sample([f for f in foods_pool if f not in foods], max(0, rng.randint(2, 4) - len(foods)))
    distances = [distance] if distance is not None else []
    distances += rng.sample([d for d in dist_pool if d not in distances], 2)
    found = {"boxes": [f"{b} box" for b in sorted(boxes)], "foods": sorted(foods)}
    return [canonical(g) for g in candidate_goals(found, sorted(distances))]


def grounding_examples(split: str, count: int) -> list[dict]:
    out = []
    for i in range(count):
        rng = random.Random(f"ground:{split}:{i}")
        family = FAMILIES[i % len(FAMILIES)]
        goal = draw_goal(family, split, rng)
        candidates = scene_candidates(goal, split, rng)
        (text,) = phrasings(goal, split, rng, 1)
        out.append({"family": family, "instruction": text, "canonical": canonical(goal), "candidates": candidates})
    return out


async def planning_states(split: str, sizes: Sizes) -> list[dict]:
    out = []
    for family in FAMILIES:
        factor = sizes.train_factor.get(family, 1) if split == "train" else 1
        for i in range(sizes.episodes[split] * factor):
            rng = random.Random(f"plan:{split}:{family}:{i}")
            goal = draw_goal(family, split, rng)
            for state in await episode(goal, rng, sizes.max_steps, surroundings(goal, split, rng)):
                out.append({"episode": f"{family}:{i}", **state})
    return out


def _write(path: Path, rows: list[dict]) -> str:
    data = "".join(json.dumps(r, sort_keys=True) + "\n" for r in rows).encode()
    path.write_bytes(data)
    return hashlib.sha256(data).hexdigest()


def build(folder: Path = DEFAULT_DIR, sizes: Sizes = DEFAULT_SIZES) -> dict:
    """Write ``plan-<split>.jsonl``, ``ground-<split>.jsonl`` and ``manifest.json``; return the manifest."""
    folder.mkdir(parents=True, exist_ok=True)
    manifest: dict = {"files": {}}
    for split in SPLITS:
        plans = asyncio.run(planning_states(split, sizes))
        grounds = grounding_examples(split, sizes.grounding[split])
        for name, rows in ((f"plan-{split}.jsonl", plans), (f"ground-{split}.jsonl", grounds)):
            manifest["files"][name] = {"rows": len(rows), "sha256": _write(folder / name, rows)}
        manifest["files"][f"plan-{split}.jsonl"]["after_misalignment"] = sum(r["after"] is not None for r in plans)
    digest = hashlib.sha256()
    for name in sorted(manifest["files"]):
        digest.update(f"{name}:{manifest['files'][name]['sha256']}\n".encode())
    manifest["sha256"] = digest.hexdigest()
    (folder / "manifest.json").write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n")
    return manifest


def load(folder: Path, kind: str, split: str) -> list[dict]:
    path = folder / f"{kind}-{split}.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
