"""One sim session: a scene, its running skill, the clock, stepping, checks and state.

Physics time is an integer count of physics steps, so the clock never drifts and the same seed
and calls give bit-identical state. The skill and the scene's disturbances tick at the control
rate, on step counts that are multiples of the control period, wherever a step call begins or
ends. Every public method takes the session lock: a session is safe under concurrent requests,
and different sessions run in parallel threads.
"""

import threading
import time

import mujoco

from language import SkillParseError, parse_skill
from schemas.sim import (
    AbortResponse,
    CheckResponse,
    SessionInfo,
    SkillStatus,
    StateResponse,
    StepResponse,
)
from services.sim import predicates
from services.sim.errors import SceneError
from services.sim.scenes.base import Scene
from services.sim.skills.base import SkillController


class SkillBusy(RuntimeError):
    """A skill was started while another one runs (409)."""


class Session:
    def __init__(self, session_id: str, scene: Scene) -> None:
        self.id = session_id
        self.scene = scene
        self.lock = threading.Lock()
        self.physics_dt = float(scene.model.opt.timestep)
        self.control_every = max(1, round(scene.control_dt / self.physics_dt))
        self.steps = 0
        self.skill: SkillController | None = None
        self.closed = False
        self.last_used = time.monotonic()

    def touch(self) -> None:
        self.last_used = time.monotonic()

    @property
    def sim_time(self) -> float:
        return round(self.steps * self.physics_dt, 9)

    # -- stepping (caller holds the lock)
    def _advance(self, n_steps: int) -> None:
        model, data = self.scene.model, self.scene.data
        while n_steps > 0:
            phase = self.steps % self.control_every
            if phase == 0:
                t = self.sim_time
                if self.skill is not None:
                    self.skill.tick(t)
                self.scene.control_tick(t)
            chunk = min(n_steps, self.control_every - phase)
            mujoco.mj_step(model, data, nstep=chunk)
            self.steps += chunk
            n_steps -= chunk

    def _skill_status(self) -> SkillStatus:
        return self.skill.status() if self.skill is not None else SkillStatus()

    # -- the API's verbs
    def info(self) -> SessionInfo:
        with self.lock:
            s = self.scene
            return SessionInfo(
                session_id=self.id,
                scene=s.name,
                task=s.task,
                instruction=s.instruction,
                goal=s.goal,
                objects=s.objects,
                admissible_skills=s.admissible_skills(),
                admissible_constraints=s.admissible_constraints(),
                cameras=list(s.cameras),
                physics_dt_s=self.physics_dt,
                sim_time_s=self.sim_time,
                time_limit_s=s.time_limit_s,
            )

    def start_skill(self, text: str) -> SkillStatus:
        """Start a skill; raises :class:`SceneError` (422) or :class:`SkillBusy` (409)."""
        try:
            parsed = parse_skill(text)
        except SkillParseError as exc:
            raise SceneError("skill", exc.reason) from exc
        with self.lock:
            if self.skill is not None and self.skill.running:
                raise SkillBusy(f"skill {self.skill.text!r} is running; abort it first")
            if parsed.verb == "done":
                raise SceneError("skill", "'done' ends an episode; it is no sim skill")
            controller = self.scene.make_skill(parsed, text)
            self.skill = controller
            controller.start_detail = {"goal_satisfied": bool(self.scene.goal_satisfied())}
            controller.start(self.sim_time)
            return controller.status()

    def abort(self) -> AbortResponse:
        """Stop the running skill; when none runs, nothing changes and the answer says 'idle'."""
        with self.lock:
            if self.skill is None or not self.skill.running:
                return AbortResponse(skill=SkillStatus(), sim_time_s=self.sim_time)
            self.skill.abort(self.sim_time)
            return AbortResponse(skill=self.skill.status(), sim_time_s=self.sim_time)

    def step(self, dt_s: float) -> StepResponse:
        with self.lock:
            self._advance(max(1, round(dt_s / self.physics_dt)))
            return StepResponse(sim_time_s=self.sim_time, skill=self._skill_status(), events=self.scene.events.drain())

    def state(self) -> StateResponse:
        with self.lock:
            s = self.scene
            return StateResponse(
                sim_time_s=self.sim_time,
                bodies=s.bodies(),
                held=s.held(),
                predicates=s.predicates(),
                goal_satisfied=s.goal_satisfied(),
                skill=self._skill_status(),
            )

    def check(self, constraints: list[str]) -> CheckResponse:
        with self.lock:
            return CheckResponse(sim_time_s=self.sim_time, results=predicates.check(self.scene, constraints))

    def close(self) -> None:
        with self.lock:
            self.closed = True
            self.scene.close()
