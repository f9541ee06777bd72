"""The paper's experiment sweeps as data: which task, which disturbance levels, which policies.

A suite is settings (a task and its disturbance levels: the rows of a paper table) crossed with
variants (a policy and its episode options: the columns). Every variant of a cell sees the same
episode seeds, so policies are compared on the same scenes and disturbance draws.
"""

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from schemas.orchestrator import TaskCreate
from schemas.tasks import Disturbances, TaskParams

Metric = Literal["success", "exec_time", "n_plans", "confusion"]


@dataclass(frozen=True)
class Level:
    """One disturbance level of a setting, labelled as in the paper ("p=0.2", "n=1.0"); ``params`` are
    the task parameters its episodes run with (default: the task's own draw)."""

    label: str
    disturbances: Disturbances
    params: TaskParams = field(default_factory=TaskParams)


@dataclass(frozen=True)
class Setting:
    """A task under one family of disturbances: a block of rows of a paper table."""

    name: str
    task: str
    levels: tuple[Level, ...]


@dataclass(frozen=True)
class Variant:
    """A column: a policy and the TaskCreate options it runs with."""

    name: str
    policy: str
    options: dict[str, Any] = field(default_factory=dict)
    timed: bool = True  # the paper reports execution time for this column
    # Settings of the in-process services this column's stack runs with, by service (Table 5: the
    # detector's weights, {"detector": {"scene_models": {}}}: DetectorSettings fields). A column with
    # its own settings runs on its own pool of stacks.
    services: dict[str, dict[str, Any]] = field(default_factory=dict)


@dataclass(frozen=True)
class Suite:
    name: str
    title: str
    settings: tuple[Setting, ...]
    variants: tuple[Variant, ...]
    metrics: tuple[Metric, ...]
    paper_seeds: int  # the paper's size, or the full size of a suite that is no paper table
    paper_episodes: int
    paper_table: bool = True


@dataclass(frozen=True)
class EpisodeJob:
    """One episode of a sweep: where it belongs in the table and the task to run."""

    suite: str
    setting: str
    level: str
    variant: str
    seed_index: int
    episode_index: int
    task: TaskCreate
    services: dict[str, dict[str, Any]] = field(default_factory=dict)  # the variant's (Variant.services)


def _levels(label: str, values: Sequence[float], **fixed: float) -> tuple[Level, ...]:
    key, name = {
        "p": ("drop_p", "p"),
        "n": ("place_noise_cm", "n"),
        "d": ("obstacle_density", "d"),
    }[label]
    return tuple(Level(f"{name}={v:g}", Disturbances(**{key: v}, **fixed)) for v in values)


PICK_PLACE_DROP = Setting("Pick and place with random drop p", "pick_place", _levels("p", (0.0, 0.2, 0.3)))
STACK_NOISE = Setting("Stack in order with noise n", "stack_in_order", _levels("n", (0.0, 1.0, 2.0, 3.0)))
STACK_NOISE_DROP = Setting(
    "Stack in order with noise n, random drop p=0.1", "stack_in_order", _levels("n", (0.0, 1.0, 2.0, 3.0), drop_p=0.1)
)
OBSTACLE = Setting("Obstacle-avoidance with density d", "obstacle_avoidance", _levels("d", (0.0, 0.3, 0.6)))
MOVE_BOX = Setting("Move-box with random drop p", "move_box", _levels("p", (0.0, 0.02, 0.04)))
PREPARE_FOOD = Setting(
    "Prepare-food with pick failure p1=0.1, random drop p",
    "prepare_food",
    _levels("p", (0.0, 0.02, 0.04), pick_failure_p=0.1),
)


def _hardest(setting: Setting) -> Setting:
    """The setting at its largest disturbance only (Tables 5 and 7 use the max disturbance)."""
    return Setting(setting.name, setting.task, setting.levels[-1:])


def _stack_grid(drops: Sequence[float]) -> tuple[Setting, ...]:
    return tuple(
        Setting(
            f"Stack in order with noise n, random drop p={p:g}",
            "stack_in_order",
            _levels("n", (0.0, 1.0, 2.0, 3.0), drop_p=p),
        )
        for p in drops
    )


SAYCAN = Variant("SayCan", "saycan", timed=False)
CLIPORT = Variant("CLIPort", "repeat", timed=False)
IM = Variant("IM", "inner_monologue")
PERIODIC = Variant("Periodic replan", "periodic", timed=False)
DOREMI = Variant("DoReMi", "doremi")
IM_ORACLE = Variant("IM-Oracle", "im_oracle")

# Stacks of blocks in colours no detector training frame has, on random backgrounds (B.4's unseen
# set), with Table 1's drops and place noise: the learned detector against the ground truth.
UNSEEN_STACKS = (("teal", "maroon", "gold"), ("lime", "navy", "magenta"), ("olive", "beige", "teal"))
STACK_UNSEEN = Setting(
    "Stack in order in unseen colours and backgrounds, noise n=2, random drop p=0.1",
    "stack_in_order",
    tuple(
        Level(", ".join(blocks), Disturbances(place_noise_cm=2.0, drop_p=0.1), TaskParams(blocks=blocks, unseen=True))
        for blocks in UNSEEN_STACKS
    ),
)

DETECTION_INTERVALS_S = (0.2, 0.4, 0.6, 1.0, 1.5)
TABLE5_DETECTORS = ("compact", "blip2")
# Table 5's "zero-shot transferred" detector of ours: the tabletop weights answering the room's frames
# (no room weights loaded; the refusal of an untrained scene lifted), Table 4's "before fine-tuning".
TABLETOP_WEIGHTS_IN_THE_ROOM = {"detector": {"scene_models": {}, "allow_untrained_scene": True}}

SUITES: dict[str, Suite] = {
    "table1": Suite(
        "table1",
        "Table 1: tabletop success rate and execution time under disturbances",
        (PICK_PLACE_DROP, STACK_NOISE, STACK_NOISE_DROP),
        (SAYCAN, CLIPORT, IM, DOREMI, IM_ORACLE),
        ("success", "exec_time"),
        paper_seeds=4,
        paper_episodes=12,
    ),
    "table2": Suite(
        "table2",
        "Table 2: room success rate and execution time under disturbances",
        (OBSTACLE, MOVE_BOX, PREPARE_FOOD),
        (SAYCAN, IM, PERIODIC, DOREMI, IM_ORACLE),
        ("success", "exec_time"),
        paper_seeds=5,
        paper_episodes=20,
    ),
    "table5": Suite(
        "table5",
        "Table 5: detector backends on the same episodes (max disturbance)",
        tuple(_hardest(s) for s in (OBSTACLE, MOVE_BOX, PREPARE_FOOD)),
        (
            Variant(
                "DoReMi (tabletop weights)",
                "doremi",
                {"backends": {"detector": "compact"}},
                services=TABLETOP_WEIGHTS_IN_THE_ROOM,
            ),
        )
        + tuple(Variant(f"DoReMi ({name})", "doremi", {"backends": {"detector": name}}) for name in TABLE5_DETECTORS)
        + (Variant("DoReMi (oracle)", "doremi", {"detector": "oracle"}),),
        ("success", "exec_time"),
        paper_seeds=5,
        paper_episodes=20,
    ),
    "table6": Suite(
        "table6",
        "Table 6: number of planning calls per episode",
        (OBSTACLE, MOVE_BOX, PREPARE_FOOD),
        (SAYCAN, IM, IM_ORACLE, DOREMI),
        ("n_plans", "success"),
        paper_seeds=5,
        paper_episodes=20,
    ),
    "table7": Suite(
        "table7",
        "Table 7: detection interval Δt (max disturbance)",
        tuple(_hardest(s) for s in (OBSTACLE, MOVE_BOX, PREPARE_FOOD)),
        tuple(Variant(f"Δt={dt:g}s", "doremi", {"detector_period_s": dt}) for dt in DETECTION_INTERVALS_S),
        ("success", "exec_time"),
        paper_seeds=5,
        paper_episodes=20,
    ),
    "table8": Suite(
        "table8",
        "Table 8: ensembling of consecutive detections on/off",
        _stack_grid((0.05, 0.15)),
        (
            IM,
            Variant("DoReMi (w/o ensembling)", "doremi", {"ensemble_k": 1}),
            Variant("DoReMi", "doremi", {"ensemble_k": 2}),
        ),
        ("success", "exec_time"),
        paper_seeds=4,
        paper_episodes=12,
    ),
    "table9": Suite(
        "table9",
        "Table 9: detector answers against ground truth (positive = constraint satisfied)",
        _stack_grid((0.0, 0.05, 0.1, 0.15)),
        (DOREMI,),
        ("confusion",),
        paper_seeds=4,
        paper_episodes=12,
    ),
    "unseen": Suite(
        "unseen",
        "The learned detector on unseen colours and backgrounds, against the ground truth (closed loop)",
        (STACK_UNSEEN,),
        (DOREMI, Variant("DoReMi (ground truth)", "doremi", {"detector": "oracle"})),
        ("success", "exec_time"),
        paper_seeds=4,
        paper_episodes=6,  # 24 seeds a stack
        paper_table=False,
    ),
}

# The ``constraints`` suite (D.1, evaluation/consistency.py): DoReMi episodes in these settings.
CONSISTENCY_SETTINGS: tuple[tuple[str, str, Disturbances], ...] = (
    ("Pick and place, drop p=0.3", "pick_place", Disturbances(drop_p=0.3)),
    ("Stack in order, noise n=2, drop p=0.1", "stack_in_order", Disturbances(place_noise_cm=2.0, drop_p=0.1)),
    ("Move-box, drop p=0.04", "move_box", Disturbances(drop_p=0.04)),
    ("Obstacle-avoidance, density d=0.6", "obstacle_avoidance", Disturbances(obstacle_density=0.6)),
)


EPISODE_SUITES = tuple(SUITES)
ALL_SUITES = (*EPISODE_SUITES, "constraints")
SEED_STRIDE = 10_000


def episode_seed(base_seed: int, seed_index: int, episode_index: int) -> int:
    """The sim seed of one episode; identical across variants (common random numbers)."""
    return base_seed + seed_index * SEED_STRIDE + episode_index


def jobs(
    suite: Suite,
    seeds: int,
    episodes: int,
    base_seed: int = 0,
    max_levels: int | None = None,
    extra_options: dict[str, Any] | None = None,
    columns: Sequence[str] | None = None,
) -> Iterator[EpisodeJob]:
    """Every episode of the sweep; ``max_levels`` keeps the first (smallest) levels of each setting,
    ``columns`` only the variants of those names (default: all). A column's episodes are the same
    whichever others run beside it: its seeds and options depend on it alone."""
    if seeds < 1 or episodes < 1:
        raise ValueError(f"seeds and episodes must be >= 1, got {seeds} and {episodes}")
    variants = select_columns(suite, columns)
    for setting in suite.settings:
        for level in setting.levels[:max_levels]:
            for variant in variants:
                options = {**(extra_options or {}), **variant.options}
                for seed_index in range(seeds):
                    for episode_index in range(episodes):
                        task = TaskCreate(
                            task=setting.task,
                            seed=episode_seed(base_seed, seed_index, episode_index),
                            params=level.params,
                            disturbances=level.disturbances,
                            policy=variant.policy,
                            clock="fast",
                            **options,
                        )
                        yield EpisodeJob(
                            suite.name,
                            setting.name,
                            level.label,
                            variant.name,
                            seed_index,
                            episode_index,
                            task,
                            variant.services,
                        )


def select_columns(suite: Suite, columns: Sequence[str] | None) -> tuple[Variant, ...]:
    """The suite's variants named in ``columns``, in the suite's order (None: all of them)."""
    if columns is None:
        return suite.variants
    names = [v.name for v in suite.variants]
    unknown = [c for c in columns if c not in names]
    if unknown or not columns:
        raise ValueError(
            f"--columns: {', '.join(map(repr, unknown)) or 'none given'} not a column of {suite.name}; "
            f"its columns: {', '.join(names)}"
        )
    return tuple(v for v in suite.variants if v.name in columns)


def episodes_per_draw(name: str, max_levels: int | None = None) -> tuple[int, int]:
    """(levels, policies) of a suite: it runs levels × policies × seeds × episodes episodes."""
    if name == "constraints":
        return len(CONSISTENCY_SETTINGS[:max_levels] if max_levels else CONSISTENCY_SETTINGS), 1
    suite = get_suite(name)
    return sum(len(s.levels[:max_levels]) for s in suite.settings), len(suite.variants)


def get_suite(name: str) -> Suite:
    try:
        return SUITES[name]
    except KeyError:
        raise ValueError(f"unknown suite {name!r}; valid: {', '.join(ALL_SUITES)}, all") from None
