"""Planner service contract (paper 4.1, 4.2, appendix D)."""

from typing import Annotated, Literal

from pydantic import ConfigDict, Field

from schemas.base import ModelWork, WireModel
from schemas.tasks import SceneName, TaskName

FeedbackKind = Literal["violation", "detector", "success", "scene"]

EXAMPLE_INSTRUCTION = "Stack blocks in the order of blue, red, and green"
EXAMPLE_SKILLS = [
    "Pick the blue block",
    "Pick the red block",
    "Pick the green block",
    "Place the red block on the blue block",
    "Place the green block on the red block",
    "Place the red block on the table",
]
EXAMPLE_CONSTRAINTS = [
    "The robot is holding red block",
    "The robot is not holding red block",
    "The robot is holding green block",
    "The red block is on the blue block",
    "The green block is on the red block",
]


class Feedback(WireModel):
    """Feedback appended to a history entry, rendered as in the paper's prompts (D.2, D.3):

    - ``violation``: ``[Constraint violation: <text>]`` (DoReMi's monitor, mid-skill: the skill was
      aborted and a held object stays held)
    - ``detector``: ``[Detector: <text>]`` (D.3's timeline: a report after the step ended, or what
      an aborted skill had already done, e.g. "The robot is not holding green block")
    - ``success``: ``[Success: yes|no]`` (Inner Monologue's success detector), or
      ``[Success: no, <reason>]`` when the sim refused or failed the skill with that reason
    - ``scene``: ``[Scene: <text>]`` (Inner Monologue's scene descriptor)
    """

    kind: FeedbackKind
    text: str = Field(max_length=500)


class HistoryEntry(WireModel):
    """One executed step: ``(n) <step>, [Constraint: <c1>, <c2>]`` plus its feedback."""

    step: str = Field(min_length=1, max_length=200)
    constraints: list[str] = Field(default_factory=list, max_length=32)
    feedback: list[Feedback] = Field(default_factory=list, max_length=8)


class PlanRequest(WireModel):
    """``POST /v1/plan``: plan the next step and its constraints.

    ``admissible_skills`` and ``admissible_constraints`` are the sim session's (its
    ``SessionInfo``, ``GET /v1/sessions/{id}`` of the sim service)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "instruction": EXAMPLE_INSTRUCTION,
                    "scene": "tabletop",
                    "admissible_skills": EXAMPLE_SKILLS,
                    "admissible_constraints": EXAMPLE_CONSTRAINTS,
                    "history": [
                        {
                            "step": "Pick the red block",
                            "constraints": ["The robot is holding red block"],
                            "feedback": [{"kind": "violation", "text": "The robot is not holding red block"}],
                        }
                    ],
                }
            ]
        }
    )

    instruction: str = Field(min_length=1, max_length=500)
    scene: Literal["tabletop", "room"] = Field(description="Selects the few-shot examples.")
    admissible_skills: list[str] = Field(
        min_length=1,
        max_length=512,
        description="The skills the planner may choose from ('Done' is implied): the sim session's "
        "`admissible_skills` (SessionInfo of POST/GET /v1/sessions on the sim service).",
    )
    admissible_constraints: list[str] = Field(
        default_factory=list,
        max_length=2048,
        description="The constraint phrases the planner may write: the sim session's `admissible_constraints`.",
    )
    history: list[HistoryEntry] = Field(
        default_factory=list, max_length=128, description="The steps executed so far, with their feedback."
    )


class GroundedGoal(WireModel):
    """A task's structured goal (``language.goals.Goal``): what the sim judges success by."""

    family: TaskName
    scene: SceneName
    objects: list[str] = Field(default_factory=list, description="The objects in order (a stack bottom first).")
    target: str | None = Field(default=None, description="Where they go: 'fixture', 'plate', 'place b'.")
    source: str | None = Field(default=None, description="Where from (move box: 'place a').")
    distance_m: float | None = Field(default=None, description="Obstacle course: the finish line's distance.")


# The goal of the README's instruction, "Stack blocks in the order of blue, red, and green" (examples).
EXAMPLE_GOAL = {
    "family": "stack_in_order",
    "scene": "tabletop",
    "objects": ["blue block", "red block", "green block"],
    "target": None,
    "source": None,
    "distance_m": None,
}

# An object's or place's name: at least one letter or digit ('red block', 'place A').
ObjectName = Annotated[str, Field(min_length=1, max_length=100, pattern=r"[A-Za-z0-9]")]


class GroundRequest(WireModel):
    """``POST /v1/ground``: a free-form instruction → the goal it means in a scene, before an episode."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "instruction": "Stack the blocks so that blue is at the bottom, then red, then green on top.",
                    "scene": "tabletop",
                    "task": "stack_in_order",
                    "objects": ["red block", "green block", "blue block", "yellow block"],
                    "places": ["fixture", "table"],
                }
            ]
        }
    )

    instruction: str = Field(min_length=1, max_length=500)
    scene: SceneName
    task: TaskName | None = Field(default=None, description="The task family the instruction must ask for.")
    objects: list[ObjectName] = Field(
        min_length=1, max_length=256, description="Every object a session of the scene can contain."
    )
    places: list[ObjectName] = Field(default_factory=list, max_length=16, description="The scene's places.")


class GroundResponse(ModelWork):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "backend": "symbolic",
                    "model": "symbolic-planner",
                    "latency_ms": 0.4,
                    "goal": EXAMPLE_GOAL,
                    "instruction": "Stack blocks in the order of blue, red, and green",
                    "grounded_by": "rules",
                }
            ]
        }
    )

    goal: GroundedGoal
    instruction: str = Field(description="The goal's canonical instruction (the sim's wording).")
    grounded_by: Literal["rules", "model"] = Field(
        description="'rules': the paraphrase rules; 'model': the backend's language model."
    )


class CandidateScore(WireModel):
    skill: str
    logprob: float


class PlanResponse(ModelWork):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "backend": "symbolic",
                    "model": "symbolic-planner",
                    "latency_ms": 0.3,
                    "step": "Pick the red block",
                    "done": False,
                    "constraints": ["The robot is holding red block"],
                    "added": ["The robot is holding red block"],
                    "removed": [],
                    "active_constraints": [],
                    "scores": None,
                    "prompt": None,
                }
            ]
        }
    )

    step: str = Field(description="One of the admissible skills, or 'Done'.")
    done: bool
    constraints: list[str] = Field(description="The full constraint set to monitor while the next step runs.")
    added: list[str] = Field(default_factory=list, description="Constraints this step adds (Table 10: '+').")
    removed: list[str] = Field(default_factory=list, description="Constraints this step removes (Table 10: '-').")
    active_constraints: list[str] = Field(
        default_factory=list,
        description=(
            "The set to monitor while the planned step itself runs: for step 1 the '(0) Start' set; "
            "after a normal step the previous response's `constraints`; after a misalignment the set "
            "monitored during that step, corrected by the feedback (violated constraints and what stood "
            "on them are dropped, and the block a place let go of: only a place that ran to its end, "
            "i.e. not one stopped mid-skill by a 'violation' or refused by the sim). "
            "`added`/`removed` are relative to it."
        ),
    )
    scores: list[CandidateScore] | None = Field(
        default=None, description="Per-candidate scores, where the backend has them."
    )
    prompt: str | None = Field(default=None, description="The prompt the backend saw.")
    goal: GroundedGoal | None = Field(
        default=None, description="The goal the instruction states (None: not a canonical instruction)."
    )


class FullPlanRequest(WireModel):
    """``POST /v1/plan/full``: an open-loop plan of the whole task (the SayCan baseline)."""

    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "instruction": EXAMPLE_INSTRUCTION,
                    "scene": "tabletop",
                    "admissible_skills": EXAMPLE_SKILLS,
                    "admissible_constraints": EXAMPLE_CONSTRAINTS,
                    "max_steps": 8,
                }
            ]
        }
    )

    instruction: str = Field(min_length=1, max_length=500)
    scene: Literal["tabletop", "room"]
    admissible_skills: list[str] = Field(
        min_length=1, max_length=512, description="The sim session's `admissible_skills` (as for /v1/plan)."
    )
    admissible_constraints: list[str] = Field(
        default_factory=list, max_length=2048, description="The sim session's `admissible_constraints`."
    )
    max_steps: int = Field(default=24, ge=1, le=64)


class PlannedStep(WireModel):
    step: str
    constraints: list[str] = Field(default_factory=list)


class FullPlanResponse(ModelWork):
    model_config = ConfigDict(
        json_schema_extra={
            "examples": [
                {
                    "backend": "symbolic",
                    "model": "symbolic-planner",
                    "latency_ms": 1.2,
                    "steps": [
                        {"step": "Pick the red block", "constraints": ["The robot is holding red block"]},
                        {"step": "Place the red block on the blue block", "constraints": []},
                        {"step": "Done", "constraints": []},
                    ],
                }
            ]
        }
    )

    steps: list[PlannedStep]
