"""The interface every scene implements; the session, API and checker know only this.

A scene owns one MuJoCo model and its data, its robot, its objects, its task (goal and success
from ground truth, episode time limit) and its disturbances. The session steps the physics and
calls :meth:`Scene.control_tick` and the running skill's ``tick`` at the control rate.
"""

from abc import ABC, abstractmethod
from typing import ClassVar, Protocol

import mujoco
import numpy as np

from language import Predicate, Skill
from schemas.sim import BodyPose, PredicateValue
from schemas.tasks import TaskSpec
from services.sim.disturbances import DisturbanceStreams
from services.sim.events import EventLog
from services.sim.skills.base import SkillController

HAND = "robot hand"  # bodies_showing's name for the gripper: an empty hand in view answers "holding" no


class Task(Protocol):
    """What a scene needs of its task (``services/sim/tasks/<scene>.py``)."""

    @property
    def instruction(self) -> str: ...

    @property
    def goal(self) -> str: ...

    @property
    def time_limit_s(self) -> float: ...


class Scene(ABC):
    """One simulated world: model building, objects, skills, ground-truth predicates, task goal."""

    name: str
    layout_salt: ClassVar[int]  # mixed with the seed into the layout generator; differs per scene
    model: mujoco.MjModel
    data: mujoco.MjData
    events: EventLog
    cameras: list[str]
    control_dt: float
    task: str
    task_def: Task
    instruction: str
    goal: str
    time_limit_s: float
    disturbances: DisturbanceStreams

    def __init__(self, spec: TaskSpec, *, control_dt: float) -> None:
        """What every scene sets up first, before it builds its model from ``self.layout_rng``.

        The layout generator is seeded by the task's seed and the scene's salt; the task is made
        from the spec with it first (a task the spec leaves open is drawn from the seed), then the
        subclass draws its layout from the same generator. Disturbances have streams of their own
        (``DisturbanceStreams``), so a layout never shifts a disturbance's draws.
        """
        self.layout_rng = np.random.default_rng(np.random.SeedSequence([spec.seed, self.layout_salt]))
        self.task_def = self.make_task(spec, self.layout_rng)
        self.task = spec.task
        self.instruction = self.task_def.instruction
        self.goal = self.task_def.goal
        self.time_limit_s = self.task_def.time_limit_s
        self.control_dt = control_dt
        self.events = EventLog()
        self.disturbances = DisturbanceStreams(spec.disturbances, spec.seed)
        self._body: dict[str, int] = {}  # movable object name -> MuJoCo body id, filled by the subclass

    def object_speed(self, name: str) -> float:
        """Linear speed (m/s) of a movable object; 0 for what never moves (a fixture, a place)."""
        if name not in self._body:
            return 0.0
        velocity = np.zeros(6)  # rotational, then linear, in the world frame
        mujoco.mj_objectVelocity(self.model, self.data, mujoco.mjtObj.mjOBJ_BODY, self._body[name], velocity, 0)
        return float(np.linalg.norm(velocity[3:]))

    def bodies_showing(self) -> dict[int, str]:
        """MuJoCo body id → the name a question uses for what that body shows in a frame.

        Collection asks a camera's segmentation which of them are in view, so a label is only put
        on a question the frame can answer (``collection/observability.py``). Default: the movable
        objects; a scene adds its places and the robot's hand (``HAND``).
        """
        return {i: n for n, i in self._body.items()}

    @abstractmethod
    def make_task(self, spec: TaskSpec, rng: np.random.Generator) -> Task:
        """The task instance of ``spec`` (params, else instruction, else drawn from ``rng``)."""

    @property
    @abstractmethod
    def objects(self) -> list[str]:
        """Names of the objects skills and constraints may name, e.g. 'red block', 'fixture'."""

    @abstractmethod
    def admissible_skills(self) -> list[str]:
        """Every skill string the scene accepts, in the paper's phrasing (D.2)."""

    @abstractmethod
    def admissible_constraints(self) -> list[str]:
        """Canonical constraint texts (``language.render_constraint``) over the objects."""

    @abstractmethod
    def make_skill(self, skill: Skill, text: str) -> SkillController:
        """A controller for a parsed skill; raises :class:`SceneError` for an unknown object or verb."""

    @abstractmethod
    def resolve_object(self, name: str, field: str = "object") -> str:
        """A name as written in a text → the scene's object name; raises :class:`SceneError`."""

    def validate(self, predicate: Predicate) -> None:
        """Raise :class:`SceneError` for a resolved predicate the scene cannot judge (checked before any evaluation)."""

    @abstractmethod
    def evaluate(self, predicate: Predicate) -> bool:
        """Ground truth of a positive predicate over resolved object names."""

    @abstractmethod
    def predicates(self) -> list[PredicateValue]:
        """Every ground-truth predicate of the scene now (state endpoint)."""

    @abstractmethod
    def goal_satisfied(self) -> bool:
        """The task goal, judged from ground truth."""

    @abstractmethod
    def held(self) -> str | None:
        """The object the robot holds."""

    @abstractmethod
    def bodies(self) -> list[BodyPose]:
        """Poses of the objects and the robot's end effector."""

    def control_tick(self, t: float) -> None:
        """Disturbances and monitors that run every control tick (drops, collapses)."""

    def close(self) -> None:
        """Release what the scene holds beyond its model and data."""
