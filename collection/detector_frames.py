"""``doremi dataset collect``: labelled detector frames from scripted sim episodes with disturbances (B.4).

Episodes run in process on the sim's own session class (``services.sim.runner``): the scene's
scripted expert chooses each skill from ground truth, open loop (no monitor: a violated constraint
is what the frames should show, not something to recover from), a frame of the scene's camera is
taken every 0.2 s of sim time (the detector's period, 4.3), and each frame gets the scene's
constraint questions labelled by the sim's checker, balanced yes/no, phrasing varied. Drops,
place noise and pick failures make the negatives real: a block that was held a moment ago and
lies on the table now. Splits differ by seed; the unseen split draws from unseen colours and
random backgrounds (B.4). An episode runs to the scene's time limit (``SessionInfo.time_limit_s``)
unless the config sets one.

Scene-agnostic: a scene joins by a :class:`SceneRecipe` (its tasks and camera) and its expert
in ``services.sim.experts``.
"""

import json
import logging
import random
import time
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2

from collection.observability import answerable, in_view
from collection.phrasing import constraint_text
from collection.randomise import randomise_appearance
from language import Predicate, SkillParseError, normalize_name, parse_skill, question_for
from schemas.sim import StepResponse, missing_cameras, view_cameras
from schemas.tasks import Disturbances, TaskParams, TaskSpec
from services.detector.dataset.checksums import write_checksums
from services.detector.dataset.format import SPLITS, LabelledRow, write_rows
from services.sim.runner import FRAME_PERIOD_S, open_session, run_episode
from services.sim.session import Session

log = logging.getLogger("doremi.detector.collect")

SPLIT_SEED_BASE = {"train": 0, "val": 100_000, "test": 200_000, "unseen": 300_000}
DEFAULT_EPISODES = {
    "train": 480,
    "val": 24,
    "test": 24,
    "unseen": 24,
}  # ~4 min of collection; 80 training episodes were memorised


@dataclass(frozen=True)
class SceneRecipe:
    scene: str
    tasks: tuple[str, ...]
    camera: str
    # Label only the questions the frame can answer (collection/observability.py): the room's camera
    # looks ahead and misses most of the room; the tabletop's front camera sees the whole workspace.
    answerable_only: bool = False


# Paper 5.1/B.4: the tabletop detector sees a third-person camera, the humanoid's a first-person one.
RECIPES = {
    "tabletop": SceneRecipe("tabletop", ("pick_place", "stack_in_order"), "front"),
    "room": SceneRecipe(
        "room", ("obstacle_avoidance", "move_box", "prepare_food"), "first_person", answerable_only=True
    ),
}


@dataclass(frozen=True)
class CollectConfig:
    scene: str = "tabletop"
    episodes: dict[str, int] = field(default_factory=lambda: dict(DEFAULT_EPISODES))
    frame_size: int = 224  # per view
    camera: str | None = None  # default: the scene's (RECIPES); 'front+wrist' stores both views side by side
    jpeg_quality: int = 90
    questions_per_frame: int = 6  # at most; half yes, half no
    negated_fraction: float = 0.25
    seed: int = 0
    time_limit_s: float | None = None  # default: the scene's episode limit (SessionInfo.time_limit_s)
    # Of the training episodes, this fraction is rendered with random backgrounds, lights and a jittered
    # camera (collection/randomise.py); val, test and unseen never are.
    randomised_train_fraction: float = 0.5
    # Every how many ticks a frame is labelled (1: every 0.2 s). The room's committed evaluation splits
    # are labelled every 5th (1 s, as B.4 labels its demonstrations), which keeps them a few MB.
    label_every: int = 1
    # Label only what the frame can answer; None: the scene's recipe (room yes, tabletop no).
    answerable_only: bool | None = None
    # Task families to collect, taken in turn; None: the scene's (RECIPES). More of one family's states
    # for training (the room's move box: a box held low over its place); evaluation splits keep all.
    tasks: tuple[str, ...] | None = None
    # Label only the frames of a running put or place (a "place" skill to the parser): the object held low over its
    # target and the instants after its release, the states where "holding X" and "X on Y" trade places
    # within a few pixels. Hard cases for more training data; evaluation splits keep every frame.
    placing_only: bool = False

    def answerable_only_for(self, recipe: SceneRecipe) -> bool:
        return recipe.answerable_only if self.answerable_only is None else self.answerable_only

    def tasks_for(self, recipe: SceneRecipe) -> tuple[str, ...]:
        if self.tasks is None:
            return recipe.tasks
        unknown = [t for t in self.tasks if t not in recipe.tasks]
        if unknown or not self.tasks:
            raise ValueError(
                f"tasks: {', '.join(unknown) or 'none given'} not a task of the {recipe.scene} scene; "
                f"its tasks: {', '.join(recipe.tasks)}"
            )
        return self.tasks

    def __post_init__(self) -> None:
        if self.label_every < 1:
            raise ValueError(f"label_every must be at least 1, got {self.label_every}")


def disturbances_for(scene: str, rng: random.Random) -> Disturbances:
    """Disturbances of the paper's sweeps (5.1: drop p ≤ 0.15 /s, place noise n ≤ 3 cm; 5.2.1: obstacle
    density d ≤ 0.6), a few stronger."""
    if scene == "room":
        return Disturbances(
            drop_p=rng.choice([0.0, 0.05, 0.1, 0.2]),
            pick_failure_p=rng.choice([0.0, 0.1]),
            obstacle_density=rng.choice([0.3, 0.6, 0.9]),
        )
    return Disturbances(
        drop_p=rng.choice([0.0, 0.05, 0.1, 0.15, 0.3, 0.5]),
        place_noise_cm=rng.choice([0.0, 1.0, 2.0, 3.0, 4.0]),
        pick_failure_p=rng.choice([0.0, 0.0, 0.1, 0.2]),
    )


def episode_specs(
    recipe: SceneRecipe, split: str, n: int, seed: int, tasks: tuple[str, ...] | None = None
) -> Iterator[TaskSpec]:
    """The split's episodes: ``tasks`` (default: the recipe's) in turn, seeds from the split's base."""
    tasks = tasks or recipe.tasks
    base = SPLIT_SEED_BASE[split] + seed * 1000
    for i in range(n):
        rng = random.Random(base + i)
        yield TaskSpec(
            scene=recipe.scene,
            task=tasks[i % len(tasks)],
            seed=base + i,
            params=TaskParams(unseen=split == "unseen"),
            disturbances=disturbances_for(recipe.scene, rng),
        )


class LabelSampler:
    """Picks a frame's questions: as many 'yes' as 'no', the informative ones first.

    A predicate whose truth changed in the last second (a drop, a collapse, a grasp) and one
    about the held object are the ones a monitor asks about; they are weighted up.
    """

    def __init__(self, per_frame: int, negated_fraction: float, rng: random.Random) -> None:
        self.per_frame = per_frame
        self.negated_fraction = negated_fraction
        self.rng = rng
        self.history: list[dict[Predicate, bool]] = []

    def observe(self, truth: dict[Predicate, bool]) -> None:
        """A tick whose frame is not labelled: its truth still counts for what changed recently."""
        self.history.append(truth)

    def sample(self, truth: dict[Predicate, bool], held: str | None) -> list[tuple[Predicate, bool]]:
        recent = self.history[-int(1.0 / FRAME_PERIOD_S) :]
        changed = {p for p in truth if any(past.get(p, truth[p]) != truth[p] for past in recent)}
        self.history.append(truth)

        def weight(p: Predicate) -> float:
            w = 1.0
            if p in changed:
                w += 6.0
            if held is not None and held in p.args:
                w += 3.0
            if p.name == "on" and p.args[1] == "table":
                w *= 0.3  # most blocks are on the table most of the time: ask, but less often
            return w

        yes = [p for p, v in truth.items() if v]
        no = [p for p, v in truth.items() if not v]
        k = min(len(yes), len(no), self.per_frame // 2)
        if k == 0:  # one-sided (the room's obstacle-only task): ask now and then, balance comes across frames
            pool = yes or no
            return [(self.rng.choice(pool), bool(yes))] if pool and self.rng.random() < 0.5 else []
        picked = [(p, True) for p in self._weighted(yes, k, weight)] + [
            (p, False) for p in self._weighted(no, k, weight)
        ]
        return picked

    def _weighted(self, items: list[Predicate], k: int, weight) -> list[Predicate]:
        keys = [(self.rng.random() ** (1.0 / weight(p)), i) for i, p in enumerate(items)]  # Efraimidis-Spirakis
        return [items[i] for _, i in sorted(keys, reverse=True)[:k]]


def collect_episode(
    recipe: SceneRecipe, spec: TaskSpec, config: CollectConfig, root: Path, split: str, rng: random.Random
) -> list[LabelledRow]:
    """One expert episode; writes its frames and returns its labelled rows."""
    import mujoco

    session = open_session(spec, f"{split}-{spec.seed}")
    scene = session.scene
    view = config.camera or recipe.camera
    unknown = missing_cameras(view, scene.cameras)
    if unknown:
        session.close()
        raise ValueError(f"camera {unknown[0]!r} is not one of the {spec.scene} scene's: {', '.join(scene.cameras)}")
    episode_rng = random.Random(f"appearance-{spec.seed}")  # the episode's own draw: the same on every run
    if split == "train" and episode_rng.random() < config.randomised_train_fraction:
        randomise_appearance(scene.model, view_cameras(view), episode_rng)
    renderers = [
        (c, mujoco.Renderer(scene.model, height=config.frame_size, width=config.frame_size)) for c in view_cameras(view)
    ]
    segmenters = []
    if config.answerable_only_for(recipe):
        for camera in view_cameras(view):
            segmenter = mujoco.Renderer(scene.model, height=config.frame_size, width=config.frame_size)
            segmenter.enable_segmentation_rendering()
            segmenters.append((camera, segmenter))
    sampler = LabelSampler(config.questions_per_frame, config.negated_fraction, rng)
    episode = f"{split}-{spec.task}-{spec.seed}"
    frame_dir = root / "frames" / split
    frame_dir.mkdir(parents=True, exist_ok=True)
    rows: list[LabelledRow] = []
    ticks = 0

    def label(session: Session, _: StepResponse) -> None:
        nonlocal rows, ticks
        rows += _label_frame(
            session, renderers, segmenters, recipe, config, sampler, rng, root, frame_dir, episode, split, ticks
        )
        ticks += 1

    try:  # open loop, and on past a collision: the frames after one are data too
        run_episode(session, time_limit_s=config.time_limit_s, monitor=False, end_on_collision=False, on_tick=label)
    finally:
        for _, renderer in renderers + segmenters:
            renderer.close()
        session.close()
    return rows


def _label_frame(
    session, renderers, segmenters, recipe, config, sampler, rng, root, frame_dir, episode, split, tick
) -> list[LabelledRow]:
    from services.sim.render import render_views

    state = session.state()
    truth = {Predicate(p.name, tuple(normalize_name(a) for a in p.args)): p.value for p in state.predicates}
    if tick % config.label_every or (config.placing_only and not placing(state)):
        sampler.observe(truth)
        return []
    if segmenters:
        with session.lock:
            visible = in_view(session.scene, segmenters)
        truth = {p: v for p, v in truth.items() if answerable(p, visible)}
    picked = sampler.sample(truth, state.held)
    if not picked:
        return []
    rgb, _ = render_views(session, renderers)
    path = frame_dir / f"{episode}_{tick:04d}.jpg"
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, config.jpeg_quality])
    rows = []
    for predicate, answer_yes in picked:
        negated = rng.random() < config.negated_fraction
        asked = Predicate(predicate.name, predicate.args, negated)
        rows.append(
            LabelledRow(
                frame=str(path.relative_to(root)),
                split=split,
                scene=recipe.scene,
                task=session.scene.task,
                episode=episode,
                sim_time_s=state.sim_time_s,
                constraint=constraint_text(asked, rng),
                question=question_for(predicate),
                predicate=str(predicate),
                negated=negated,
                answer_yes=answer_yes,
                satisfied=answer_yes != negated,
            )
        )
    return rows


def placing(state) -> bool:
    """A put or place is running (the sim's ``StateResponse.skill``): the room's "Put X on Y" and the
    tabletop's "Place X on Y" both parse to the verb "place"."""
    if state.skill.state != "running" or not state.skill.skill:
        return False
    try:
        return parse_skill(state.skill.skill).verb == "place"
    except SkillParseError:
        return False


def collect(root: Path, config: CollectConfig = CollectConfig(), splits: tuple[str, ...] = SPLITS) -> dict:
    """Collect the named splits under ``root``; returns (and writes to meta.json) what was collected."""
    if config.scene not in RECIPES:
        raise ValueError(f"no collection recipe for scene {config.scene!r}; scenes: {', '.join(RECIPES)}")
    recipe = RECIPES[config.scene]
    tasks = config.tasks_for(recipe)  # refused before anything on disk changes
    meta_path = root / "meta.json"
    meta = json.loads(meta_path.read_text()) if meta_path.is_file() else {"splits": {}}
    for split in splits:
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; splits: {', '.join(SPLITS)}")
        start = time.perf_counter()
        for stale in (root / "frames" / split).glob("*.jpg"):  # a split is collected whole: no frame of the last stays
            stale.unlink()
        rng = random.Random(SPLIT_SEED_BASE[split] + config.seed)
        rows: list[LabelledRow] = []
        specs = list(episode_specs(recipe, split, config.episodes.get(split, 0), config.seed, tasks))
        for spec in specs:
            rows += collect_episode(recipe, spec, config, root, split, rng)
        write_rows(root, split, rows)
        checksum = write_checksums(root, (split,))[split]
        yes = sum(r.answer_yes for r in rows)
        meta["splits"][split] = {
            "episodes": len(specs),
            "frames": len({r.frame for r in rows}),
            "rows": len(rows),
            "answer_yes": yes,
            "satisfied": sum(r.satisfied for r in rows),
            "seeds": [s.seed for s in specs[:1]] + [s.seed for s in specs[-1:]],
            "seconds": round(time.perf_counter() - start, 1),
            "frames_sha256": checksum["frames_sha256"],
        }
        log.info("%s: %s", split, meta["splits"][split])
    meta["config"] = {
        **asdict(config),
        "camera": config.camera or recipe.camera,
        "answerable_only": config.answerable_only_for(recipe),
        "tasks": list(tasks),
    }  # resolved: training reads the camera
    meta["frame_period_s"] = FRAME_PERIOD_S
    root.mkdir(parents=True, exist_ok=True)
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    return meta
