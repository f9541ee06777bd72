"""What the episode engine needs of its services, as ``typing.Protocol``s.

The engine (``orchestrator/engine/``) is written against these, not against the httpx clients:
anything with the same methods can stand in for a service — the clients of this package, the
consistency probe's wrappers in ``evaluation/consistency.py``, the film recorder's sim wrapper in
``orchestrator/films/recorder.py``, a test double. They are ``runtime_checkable``, so a test can
assert that a wrapper still offers every method (``isinstance`` checks names, a type checker
checks signatures).

The verbs are Algorithm 1's: the planner proposes the next skill and its constraints (4.2), the
detector answers the constraints as yes/no questions on a frame (4.3), the sim runs and aborts
skills and tells the ground truth that labels every answer (orchestrator/README.md "One step").
"""

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from schemas.detector import DescribeRequest, DescribeResponse, DetectRequest, DetectResponse
from schemas.planner import FullPlanRequest, FullPlanResponse, GroundRequest, GroundResponse, PlanRequest, PlanResponse
from schemas.sim import (
    AbortResponse,
    CheckResponse,
    SessionCreate,
    SessionInfo,
    SkillStatus,
    StateResponse,
    StepResponse,
)


@dataclass(frozen=True)
class Frame:
    """One camera frame as the sim sent it, with the sim time it shows (None: the sim did not say)."""

    image: bytes
    media_type: str
    sim_time_s: float | None


@dataclass(frozen=True)
class TrainedScenes:
    """The scenes the detector's models were trained on (its /readyz ``trained_scenes``; empty: a
    general VLM, any scene) and whether it answers the others anyway (``allow_untrained_scene``)."""

    scenes: tuple[str, ...]
    allow_untrained: bool

    def refuses(self, scene: str) -> bool:
        return bool(self.scenes) and scene not in self.scenes and not self.allow_untrained


@runtime_checkable
class PlannerClient(Protocol):
    """The LLM planner: the next step and its constraints (``plan``), or the whole plan at once
    (``plan_full``, the open-loop baselines); before an episode, the goal its instruction states
    (``ground``)."""

    async def plan(self, request: PlanRequest) -> PlanResponse: ...

    async def ground(self, request: GroundRequest) -> GroundResponse: ...

    async def plan_full(self, request: FullPlanRequest) -> FullPlanResponse: ...


@runtime_checkable
class DetectorClient(Protocol):
    """The VLM detector: yes/no per constraint on a frame, a scene description, the camera its
    model reads (None when it names none), the frames per second its forward answers and the
    scenes its models were trained on (None when it does not say)."""

    async def camera(self) -> str | None: ...

    async def trained_scenes(self) -> TrainedScenes | None: ...

    async def frames_per_s(self) -> float | None: ...

    async def detect(
        self, frame: bytes, request: DetectRequest, *, media_type: str = "image/jpeg"
    ) -> DetectResponse: ...

    async def describe(
        self, frame: bytes, request: DescribeRequest, *, media_type: str = "image/jpeg"
    ) -> DescribeResponse: ...


@runtime_checkable
class SimSession(Protocol):
    """One episode's world: skills, time, frames, and the ground truth."""

    @property
    def info(self) -> SessionInfo:
        """What the sim said of the session when it opened it (scene, instruction, cameras, ...)."""
        ...

    @property
    def id(self) -> str: ...

    async def start_skill(self, skill: str) -> SkillStatus: ...

    async def step(self, dt_s: float) -> StepResponse: ...

    async def abort(self) -> AbortResponse: ...

    async def frame(self, *, camera: str, size: int) -> Frame: ...

    async def state(self) -> StateResponse: ...

    async def check(self, constraints: list[str]) -> CheckResponse: ...

    async def close(self) -> None: ...


@runtime_checkable
class SimClient(Protocol):
    """The sim service: opens the session of an episode, closes one by id (restart recovery)."""

    async def create_session(self, spec: SessionCreate) -> SimSession: ...

    async def close_session(self, session_id: str) -> None: ...
