"""Sim service contract: sessions, skills, stepping, frames, ground-truth state and checks."""

from typing import Any, Literal

from pydantic import ConfigDict, Field, field_validator

from schemas.base import WireModel
from schemas.tasks import TaskSpec

SkillState = Literal["idle", "running", "succeeded", "failed", "aborted"]
ImageFormat = Literal["jpeg", "png"]

SimEventKind = Literal[
    "skill_started",
    "skill_succeeded",
    "skill_failed",
    "skill_aborted",
    "grasped",  # the running skill picked an object up (its intended effect)
    "released",  # the running skill let an object go where it meant to (its intended effect)
    "drop",  # a held object fell (random drop disturbance)
    "pick_failure",  # the pick disturbance made a pick fail
    "place_noise",  # a place target was offset
    "collapse",  # a stacked object left the object it was on
    "obstacle_appeared",
    "collision",
    "precondition_unmet",  # a skill started whose precondition did not hold (ground truth; it runs open loop)
]


EXAMPLE_SKILL = {
    "skill": "Pick the red block",
    "state": "running",
    "reason": None,
    "started_at_s": 0.0,
    "ended_at_s": None,
}


class SessionCreate(TaskSpec):
    """``POST /v1/sessions``: the task spec; the sim builds the scene from it."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "task": "stack_in_order",
                    "instruction": "Stack blocks in the order of blue, red, and green",
                    "seed": 3,
                    "disturbances": {"drop_p": 0.1},
                }
            ]
        }
    )


class SessionInfo(WireModel):
    """What the orchestrator needs to plan over a session: its ``admissible_skills`` and
    ``admissible_constraints`` are what a planner request (``POST /v1/plan``) takes."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "session_id": "5dc0cc26e2650737",
                    "scene": "tabletop",
                    "task": "stack_in_order",
                    "instruction": "Stack blocks in the order of blue, red, and green",
                    "goal": "the blue block on the table, the red block on the blue block, "
                    "the green block on the red block",
                    "objects": [
                        "blue block",
                        "red block",
                        "green block",
                        "cyan block",
                        "gray block",
                        "fixture",
                        "table",
                    ],
                    "admissible_skills": ["Pick the red block", "Place the red block on the blue block"],
                    "admissible_constraints": ["The robot is holding red block", "The red block is on the blue block"],
                    "cameras": ["front", "wrist"],
                    "physics_dt_s": 0.002,
                    "sim_time_s": 0.0,
                    "time_limit_s": 20.0,
                }
            ]
        }
    )

    session_id: str
    scene: str
    task: str
    instruction: str = Field(description="The instruction, generated from the task params when none was given.")
    goal: str = Field(description="Human-readable goal the sim judges success by.")
    objects: list[str] = Field(description="Names of the task-relevant objects, e.g. 'red block', 'fixture'.")
    admissible_skills: list[str] = Field(description="Every skill string the sim accepts now, in the paper's phrasing.")
    admissible_constraints: list[str] = Field(
        description="Constraint phrases the sim's checker understands for this scene (planner grounding)."
    )
    cameras: list[str]
    physics_dt_s: float = Field(gt=0, description="MuJoCo timestep.")
    sim_time_s: float = Field(ge=0)
    time_limit_s: float = Field(
        gt=0,
        description="The scene's episode limit in sim seconds (its task's, paper 5.1 and 5.2): an episode not done "
        "by then ends as failed. A task spec's own time_limit_s overrides it.",
    )


class SkillRequest(WireModel):
    """``POST /v1/sessions/{id}/skill``: start a skill; fails with 409 while another runs."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"skill": "Pick the red block"}]})

    skill: str = Field(min_length=1, max_length=200, description="One of the session's admissible skills.")


class SkillStatus(WireModel):
    model_config = ConfigDict(json_schema_extra={"examples": [EXAMPLE_SKILL]})

    skill: str | None = None
    state: SkillState = "idle"
    reason: str | None = Field(default=None, description="Why it failed or was aborted.")
    started_at_s: float | None = None
    ended_at_s: float | None = None


class SimEvent(WireModel):
    kind: SimEventKind
    sim_time_s: float
    object: str | None = None
    detail: dict[str, Any] = Field(default_factory=dict)


class StepRequest(WireModel):
    """``POST /v1/sessions/{id}/step``: advance sim time by ``dt_s`` (rounded to physics steps)."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"dt_s": 0.05}]})

    dt_s: float = Field(
        gt=0.0,
        le=5.0,
        description="Sim seconds to advance, rounded to whole physics steps (SessionInfo.physics_dt_s); the "
        "running skill advances with it.",
    )


class StepResponse(WireModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "sim_time_s": 0.05,
                    "skill": EXAMPLE_SKILL,
                    "events": [
                        {
                            "kind": "skill_started",
                            "sim_time_s": 0.0,
                            "object": None,
                            "detail": {"skill": "Pick the red block"},
                        }
                    ],
                }
            ]
        }
    )

    sim_time_s: float
    skill: SkillStatus
    events: list[SimEvent] = Field(default_factory=list, description="Events since the previous step call.")


class AbortResponse(WireModel):
    """``POST /v1/sessions/{id}/abort``: the skill that was stopped (state 'idle' if none ran)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "skill": {**EXAMPLE_SKILL, "state": "aborted", "reason": "aborted by request", "ended_at_s": 0.5},
                    "sim_time_s": 0.5,
                }
            ]
        }
    )

    skill: SkillStatus
    sim_time_s: float


VIEW_SEPARATOR = "+"  # camera "front+wrist": both views side by side in one frame, left to right
MAX_VIEWS = 4  # cameras one frame may join: each is a renderer and a full draw on the sim's one render thread


def view_cameras(view: str) -> list[str]:
    """'front+wrist' → ['front', 'wrist']; a plain camera name → [name]."""
    return view.split(VIEW_SEPARATOR)


def missing_cameras(view: str, cameras: list[str]) -> list[str]:
    """The cameras of ``view`` that are not among ``cameras`` (a scene's), in order."""
    return [c for c in view_cameras(view) if c not in cameras]


class FrameQuery(WireModel):
    """Query of ``GET /v1/sessions/{id}/frame``; the body is the image bytes."""

    camera: str = Field(
        default="front",
        description=f"A camera of the scene, or up to {MAX_VIEWS} joined by '+' (views side by side).",
    )
    width: int = Field(default=224, ge=16, le=1024, description="Width of one view (the frame: views × width).")
    height: int = Field(default=224, ge=16, le=1024)
    format: ImageFormat = "jpeg"
    quality: int = Field(default=90, ge=10, le=100, description="JPEG quality.")

    @field_validator("camera")
    @classmethod
    def _bounded_views(cls, camera: str) -> str:
        if len(view_cameras(camera)) > MAX_VIEWS:
            raise ValueError(f"joins {len(view_cameras(camera))} views; at most {MAX_VIEWS} (MAX_VIEWS)")
        return camera


class BodyPose(WireModel):
    name: str
    pos: list[float] = Field(min_length=3, max_length=3)
    quat: list[float] = Field(min_length=4, max_length=4, description="w, x, y, z")


class PredicateValue(WireModel):
    """A ground-truth predicate, e.g. ``holding(red block)`` or ``on(red block, blue block)``."""

    name: str
    args: list[str]
    value: bool


class StateResponse(WireModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "sim_time_s": 0.5,
                    "bodies": [{"name": "blue block", "pos": [0.549, 0.119, 0.02], "quat": [0.957, 0.0, 0.0, -0.291]}],
                    "held": None,
                    "predicates": [{"name": "holding", "args": ["red block"], "value": False}],
                    "goal_satisfied": False,
                    "skill": EXAMPLE_SKILL,
                }
            ]
        }
    )

    sim_time_s: float
    bodies: list[BodyPose]
    held: str | None = Field(default=None, description="The object the robot holds, if any (null: none).")
    predicates: list[PredicateValue]
    goal_satisfied: bool = Field(description="The task goal judged from ground truth (never by a detector).")
    skill: SkillStatus


class CheckRequest(WireModel):
    """``POST /v1/sessions/{id}/check``: constraint texts to judge against ground truth."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"constraints": ["The robot is holding red block"]}]})

    constraints: list[str] = Field(min_length=1, max_length=32)


class ConstraintTruth(WireModel):
    constraint: str
    satisfied: bool
    predicates: list[str] = Field(
        description="The predicates the text was parsed into, e.g. ['on(red block, blue block)']."
    )


class CheckResponse(WireModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "sim_time_s": 0.5,
                    "results": [
                        {
                            "constraint": "The robot is holding red block",
                            "satisfied": False,
                            "predicates": ["holding(red block)"],
                        }
                    ],
                }
            ]
        }
    )

    sim_time_s: float
    results: list[ConstraintTruth]


class SessionList(WireModel):
    """``GET /v1/sessions``: the ids of the open sessions."""

    model_config = ConfigDict(json_schema_extra={"examples": [{"sessions": ["5dc0cc26e2650737"]}]})

    sessions: list[str]
