"""Orchestrator contract: tasks (episodes) submitted over REST, their results and event log."""

from datetime import datetime
from typing import Any, Literal

from pydantic import ConfigDict, Field, StrictBool

from schemas.base import WireModel
from schemas.confusion import Confusion
from schemas.planner import EXAMPLE_GOAL, GroundedGoal
from schemas.sim import SimEvent
from schemas.tasks import TaskSpec

PolicyName = Literal["saycan", "repeat", "inner_monologue", "im_oracle", "periodic", "doremi"]
ClockName = Literal["realtime", "fast"]
DetectorMode = Literal["service", "oracle"]
TaskStatus = Literal["queued", "running", "succeeded", "failed", "cancelled", "interrupted"]

EXAMPLE_TASK_ID = "9f1c2e7d4b5a4c3e8d7f6a5b4c3d2e1f"
EXAMPLE_TASK = {
    "task": "stack_in_order",
    "instruction": "Stack blocks in the order of blue, red, and green",
    "seed": 3,
    "policy": "doremi",
    "clock": "fast",
    "disturbances": {"drop_p": 0.1},
    "record_video": True,
}
EXAMPLE_RECORD = {
    "id": EXAMPLE_TASK_ID,
    "status": "queued",
    "created_at": "2026-12-17T11:00:00Z",
    "started_at": None,
    "ended_at": None,
    "request": {**EXAMPLE_TASK, "scene": "tabletop"},
    "grounding": {
        "instruction": "Stack blocks in the order of blue, red, and green",
        "goal": EXAMPLE_GOAL,
        "grounded_by": "rules",
        "backend": "symbolic",
    },
    "result": None,
    "error": None,
    "client": "operator",
}
StepOutcome = Literal["succeeded", "failed", "aborted_violation", "aborted_replan", "aborted_time_limit", "cancelled"]


class BackendHints(WireModel):
    """The backends a task asks for. The orchestrator honours a hint that names the backend its
    planner or detector runs and refuses any other with a 422 (a service loads one backend when it
    starts); ``doremi eval`` starts in-process services with the backends its jobs name."""

    planner: str | None = None
    detector: str | None = None


class TaskCreate(TaskSpec):
    """``POST /v1/tasks``: one episode."""

    model_config = ConfigDict(json_schema_extra={"examples": [EXAMPLE_TASK]})

    policy: PolicyName = "doremi"
    clock: ClockName = "fast"
    detector: DetectorMode = Field(default="service", description="'oracle': ground truth answers (upper bound).")
    detector_period_s: float = Field(default=0.2, gt=0.0, le=10.0, description="Δt of Algorithm 1 (4.3).")
    ensemble_k: int = Field(default=2, ge=1, le=10, description="Consecutive 'no' answers that make a violation (B.4).")
    replan_period_s: float = Field(
        default=3.0, gt=0.0, le=60.0, description="Periodic re-plan baseline interval (5.2.3)."
    )
    time_limit_s: float | None = Field(
        default=None,
        gt=0.0,
        le=600.0,
        description="Default: the sim's limit for the scene (its session info's time_limit_s).",
    )
    backends: BackendHints = Field(default_factory=BackendHints)
    record_video: StrictBool = Field(
        default=False,
        description=(
            "Film the episode (the detector's frames bordered green/red, Figures 11-12); "
            "served by GET /v1/tasks/{id}/video."
        ),
    )


class StepRecord(WireModel):
    index: int = Field(ge=1)
    skill: str
    constraints: list[str] = Field(description="Constraints monitored while this step ran.")
    outcome: StepOutcome
    started_s: float
    ended_s: float
    violation: str | None = None
    reason: str | None = None


class Violation(WireModel):
    constraint: str
    step_index: int
    raised_at_s: float
    aborted_at_s: float | None = None
    detection_time_s: float | None = Field(
        default=None, description="Misalignment event to this violation (sim time); None for a false alarm."
    )
    abort_latency_s: float | None = Field(
        default=None, description="This violation raised to the skill aborted on the sim (wall time)."
    )
    ground_truth_satisfied: bool | None = Field(
        default=None, description="False for a true detection, True for a false alarm."
    )


class EpisodeResult(WireModel):
    success: bool
    exec_time_s: float = Field(description="Sim time from start to the end of the episode.")
    wall_time_s: float
    n_plans: int = Field(description="Steps the planner produced ('Done' excluded; Table 6's number of planning).")
    n_planner_calls: int = Field(default=0, description="Planner requests, 'Done' answers included.")
    steps: list[StepRecord]
    violations: list[Violation]
    detection_times_s: list[float] = Field(description="Misalignment event to violation raised.")
    abort_latencies_s: list[float] = Field(description="Violation raised to skill aborted on the sim (wall time).")
    detector_confusion: Confusion
    missed_ticks: int = Field(default=0, description="Detector ticks that got no answer (see the fault policy).")
    detector_ticks: int = Field(default=0, description="Monitor ticks the detector answered.")
    misalignment_events: int = Field(
        default=0, description="Drops, pick failures, collapses and obstacles the sim reported."
    )
    ended_reason: str
    goal: GroundedGoal | None = Field(
        default=None, description="The goal of the session's instruction, which the sim judged success by."
    )
    ground_truth: list[SimEvent] = Field(
        default_factory=list,
        description=(
            "The sim's ground truth for the record, never shown to a policy: misalignment events, unmet"
            " preconditions of open-loop skills, and each skill start with whether the goal held then."
        ),
    )
    detector_warnings: list[str] = Field(
        default_factory=list, description="Distinct warnings the detector gave, e.g. a model trained on another scene."
    )
    detector_models: list[str] = Field(
        default_factory=list,
        description=(
            "Which detector answered: 'backend/model at violation confidence c' (detect), "
            "'backend/model describing' (describe)."
        ),
    )


class EpisodeEvent(WireModel):
    seq: int = Field(ge=0)
    task_id: str
    kind: str
    sim_time_s: float | None = None
    wall_time: datetime
    data: dict[str, Any] = Field(default_factory=dict)


class Grounding(WireModel):
    """What the instruction was grounded in before the episode (``POST /v1/ground`` of the planner)."""

    instruction: str = Field(description="The goal's canonical instruction, which the sim and the planner were given.")
    goal: GroundedGoal
    grounded_by: Literal["rules", "model"]
    backend: str = Field(description="The planner backend that grounded it.")


class TaskRecord(WireModel):
    model_config = ConfigDict(json_schema_extra={"examples": [EXAMPLE_RECORD]})

    id: str
    status: TaskStatus
    created_at: datetime
    started_at: datetime | None = None
    ended_at: datetime | None = None
    request: TaskCreate
    grounding: Grounding | None = Field(
        default=None,
        description="The goal the given instruction was grounded in (None: the sim wrote the instruction).",
    )
    result: EpisodeResult | None = None
    error: str | None = None
    client: str | None = Field(
        default=None,
        description="The client that submitted it (its token's name, ORCH_TOKENS); only it sees the task. "
        "None when the orchestrator asks for no token.",
    )


class TaskAccepted(WireModel):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "id": EXAMPLE_TASK_ID,
                    "status": "queued",
                    "links": {
                        "self": f"/v1/tasks/{EXAMPLE_TASK_ID}",
                        "events": f"/v1/tasks/{EXAMPLE_TASK_ID}/events",
                        "video": f"/v1/tasks/{EXAMPLE_TASK_ID}/video",
                    },
                }
            ]
        }
    )

    id: str
    status: TaskStatus
    links: dict[str, str] = Field(
        description="URL paths of the task ('self'), its event stream ('events') and, with record_video, its "
        "film ('video')."
    )


class TaskList(WireModel):
    model_config = ConfigDict(json_schema_extra={"examples": [{"tasks": [EXAMPLE_RECORD]}]})

    tasks: list[TaskRecord]
