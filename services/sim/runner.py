"""One scripted episode in process: an expert drives a :class:`Session`, a hook sees every tick.

The loop every in-process user of the experts runs (room sweeps and tests, labelled detector
frames in ``collection/detector_frames.py``, the tabletop's scripted tests): the expert picks a
step from ground truth, the session steps ``period_s`` of sim time at a time (0.2 s: the
detector's Δt, paper 4.3) and after each step

- ``on_tick(session, step)`` runs: a caller renders frames and labels them with the checker
  (``session.check([...])``) exactly as the service would;
- with ``monitor``, the step's constraints are checked against ground truth and a violation
  aborts the skill, so the expert re-plans (DoReMi with a perfect detector, 5.2); without it
  skills run to their end (open loop, as SayCan).

The episode ends when the expert has nothing left to do, at the scene's time limit (the one the
sim publishes as ``SessionInfo.time_limit_s``), when it proposes again the skill that just failed
at once with no sim time since (an object it cannot reach: retrying would never end) or, with
``end_on_collision``, at a collision: the task is lost (5.2.1). Same seed, same calls, same
episode. ``services.sim.demo`` runs the same loop through the sim's HTTP API.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from schemas.sim import SimEvent, SkillStatus, StepResponse
from schemas.tasks import TaskSpec
from services.sim.experts import Expert, expert_for
from services.sim.scenes import SCENES
from services.sim.session import Session

FRAME_PERIOD_S = 0.2  # paper 4.3: the detector checks every Δt = 0.2 s
TickHook = Callable[[Session, StepResponse], None]


@dataclass
class EpisodeRecord:
    success: bool = False
    sim_time_s: float = 0.0
    skills: list[dict[str, Any]] = field(default_factory=list)  # skill_record()s, as the demo reports them
    events: list[SimEvent] = field(default_factory=list)
    violations: int = 0  # monitored constraints found violated (each aborted its skill)

    @property
    def collided(self) -> bool:
        return any(e.kind == "collision" for e in self.events)


def skill_record(skill: str, status: SkillStatus) -> dict[str, Any]:
    """How one step ended: its skill, end state, reason and end time."""
    return {"skill": skill, "state": status.state, "reason": status.reason, "ended_at_s": status.ended_at_s}


def open_session(spec: TaskSpec, session_id: str = "local", **scene_kw) -> Session:
    """A session outside the service (``scene_kw``: physics_dt, control_dt)."""
    return Session(session_id, SCENES.resolve(spec.scene)(spec, **scene_kw))


def run_episode(
    session: Session,
    expert: Expert | None = None,
    *,
    time_limit_s: float | None = None,
    period_s: float = FRAME_PERIOD_S,
    monitor: bool = True,
    end_on_collision: bool = True,
    on_tick: TickHook | None = None,
) -> EpisodeRecord:
    """Run ``expert`` (default: the session's scene's, :func:`expert_for`) until the goal holds or time runs out.

    ``time_limit_s``: None (or 0) for the scene's limit. ``end_on_collision=False`` plays on after
    a collision (data collection records what follows it too).
    """
    expert = expert or expert_for(session.info())
    limit = time_limit_s or session.scene.time_limit_s
    record = EpisodeRecord(False, session.sim_time)
    stuck: tuple[str, float] | None = None  # a skill that failed without sim time passing, and when
    while session.sim_time < limit and not (end_on_collision and record.collided):
        step = expert.next_step(session.state())
        if step is None or stuck == (step.skill, session.sim_time):
            break
        started_at = session.sim_time
        status = session.start_skill(step.skill)
        while status.state == "running" and session.sim_time < limit:
            response = session.step(period_s)
            status = response.skill
            record.events += response.events
            if on_tick is not None:
                on_tick(session, response)
            if monitor and step.constraints and status.state == "running":
                if not all(c.satisfied for c in session.check(step.constraints).results):
                    record.violations += 1
                    status = session.abort().skill
        expert.observe(step.skill, status.state)
        record.skills.append(skill_record(step.skill, status))
        stuck = (step.skill, started_at) if status.state == "failed" and session.sim_time == started_at else None
    final = session.state()
    record.success = final.goal_satisfied and not record.collided
    record.sim_time_s = final.sim_time_s
    return record


# -- the tabletop's earlier entry point, for its callers -------------------------------------


@dataclass
class EpisodeLog:
    """:class:`EpisodeRecord` with each step as a ``(skill, state, reason)`` triple."""

    success: bool = False
    sim_time_s: float = 0.0
    skills: list[tuple[str, str, str | None]] = field(default_factory=list)
    events: list[SimEvent] = field(default_factory=list)


def run_expert(
    session: Session,
    *,
    period_s: float = FRAME_PERIOD_S,
    time_limit_s: float | None = None,
    on_tick: TickHook | None = None,
) -> EpisodeLog:
    """:func:`run_episode` with the scene's expert, its steps as triples."""
    record = run_episode(session, period_s=period_s, time_limit_s=time_limit_s, on_tick=on_tick)
    skills = [(s["skill"], s["state"], s["reason"]) for s in record.skills]
    return EpisodeLog(record.success, record.sim_time_s, skills, record.events)
