"""Task specification and disturbances (paper sections 5.1, 5.2.1): shared by sim and orchestrator."""

from typing import Literal

from pydantic import Field, StrictBool, model_validator

from schemas.base import WireModel

SceneName = Literal["tabletop", "room"]
TaskName = Literal["pick_place", "stack_in_order", "obstacle_avoidance", "move_box", "prepare_food"]

SCENE_OF_TASK: dict[str, str] = {
    "pick_place": "tabletop",
    "stack_in_order": "tabletop",
    "obstacle_avoidance": "room",
    "move_box": "room",
    "prepare_food": "room",
}


class Disturbances(WireModel):
    """Environmental disturbances and controller imperfections; all off by default.

    Each has its own seeded random stream in the sim, so turning one on does not change the
    draws of another.
    """

    drop_p: float = Field(
        default=0.0,
        ge=0.0,
        le=10.0,
        description="Rate (per second) at which a held object drops; per tick 1-exp(-p*dt) (5.1, 5.2.1).",
    )
    place_noise_cm: float = Field(
        default=0.0,
        ge=0.0,
        le=10.0,
        description="Place positions are offset by a radius uniform in [0, n] cm (5.1).",
    )
    pick_failure_p: float = Field(
        default=0.0, ge=0.0, le=1.0, description="Probability that a pick fails (p1 of 5.2.1)."
    )
    obstacle_density: float = Field(
        default=0.0,
        ge=0.0,
        le=1.0,
        description="Density d of obstacles that appear ahead of the robot (room, 5.2.1).",
    )


class TaskParams(WireModel):
    """Structured task parameters; any left out are drawn from the seed or parsed from the instruction."""

    blocks: list[str] | None = Field(
        default=None,
        min_length=2,
        max_length=4,
        description="stack_in_order: block colours bottom first, e.g. ['blue', 'red', 'green'].",
    )
    block: str | None = Field(default=None, description="pick_place: the block colour to put in the fixture.")
    box: str | None = Field(default=None, description="move_box: the box colour.")
    foods: list[str] | None = Field(
        default=None, min_length=1, max_length=5, description="prepare_food: the foods to put on the plate."
    )
    finish_distance_m: float | None = Field(
        default=None, ge=1.0, le=30.0, description="obstacle_avoidance: distance of the finish line."
    )
    unseen: StrictBool = Field(
        default=False, description="Use the unseen object set and random backgrounds (B.4), where the scene has them."
    )


class TaskSpec(WireModel):
    """What to run: a scene, one of its tasks, an optional instruction, a seed, disturbances."""

    scene: SceneName | None = Field(default=None, description="Defaults to the scene of the task.")
    task: TaskName
    instruction: str | None = Field(
        default=None,
        min_length=1,
        max_length=500,
        description="Natural-language instruction; generated from params when left out.",
    )
    params: TaskParams = Field(default_factory=TaskParams)
    seed: int = Field(default=0, ge=0, le=2**31 - 1)
    disturbances: Disturbances = Field(default_factory=Disturbances)

    @model_validator(mode="after")
    def _scene_matches_task(self) -> "TaskSpec":
        expected = SCENE_OF_TASK[self.task]
        if self.scene is None:
            self.scene = expected  # type: ignore[assignment]
        elif self.scene != expected:
            raise ValueError(f"task '{self.task}' belongs to scene '{expected}', not '{self.scene}'")
        return self
