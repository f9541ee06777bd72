"""Scripted episodes in process, without HTTP: for data collection (labelled detector frames) and sweeps.

The expert drives a :class:`Session` directly; every ``period_s`` of sim time the hook sees the
session and the step's answer, so a caller can render frames and label them with the checker
(``session.check([...])``) exactly as the service would. Same seed, same calls, same episode.
"""

from collections.abc import Callable
from dataclasses import dataclass, field

from schemas.sim import SimEvent, StepResponse
from schemas.tasks import TaskSpec
from services.sim.expert import next_skill, task_blocks
from services.sim.scenes import SCENES
from services.sim.session import Session

TickHook = Callable[[Session, StepResponse], None]


@dataclass
class EpisodeLog:
    success: bool = False
    sim_time_s: float = 0.0
    skills: list[tuple[str, str, str | None]] = field(default_factory=list)
    events: list[SimEvent] = field(default_factory=list)


def open_session(spec: TaskSpec, session_id: str = "local", **scene_kw) -> Session:
    """A session outside the service (``scene_kw``: physics_dt, control_dt)."""
    return Session(session_id, SCENES.resolve(spec.scene)(spec, **scene_kw))


def run_expert(
    session: Session, *, period_s: float = 0.2, time_limit_s: float = 20.0, on_tick: TickHook | None = None
) -> EpisodeLog:
    """Run the tabletop expert to the goal or the time limit, calling ``on_tick`` after every step."""
    scene = session.scene
    blocks = task_blocks(scene.task, scene.instruction)
    log = EpisodeLog()
    while session.sim_time < time_limit_s:
        skill = next_skill(scene.task, blocks, session.state())
        if skill is None:
            break
        status = session.start_skill(skill)
        while status.state == "running" and session.sim_time < time_limit_s:
            step = session.step(period_s)
            log.events += step.events
            status = step.skill
            if on_tick is not None:
                on_tick(session, step)
        log.skills.append((skill, status.state, status.reason))
    log.success = scene.goal_satisfied()
    log.sim_time_s = session.sim_time
    return log
