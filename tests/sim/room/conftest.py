"""Room-scene test helpers: sessions built the way the service builds them, skills run to their end."""

import os

os.environ.setdefault("MUJOCO_GL", "osmesa")

from schemas.tasks import Disturbances, TaskParams, TaskSpec  # noqa: E402
from services.sim.config import SimSettings  # noqa: E402
from services.sim.experts.room import RoomExpert, task_objects  # noqa: E402
from services.sim.scenes.room import RoomScene  # noqa: E402
from services.sim.session import Session  # noqa: E402
from tests.sim.conftest import run_to_end  # noqa: E402

SETTINGS = SimSettings()


def room_session(task: str, seed: int = 0, *, params: dict | None = None, **disturbances) -> Session:
    spec = TaskSpec(
        task=task, seed=seed, params=TaskParams(**(params or {})), disturbances=Disturbances(**disturbances)
    )
    scene = RoomScene(spec, physics_dt=SETTINGS.physics_dt_s, control_dt=SETTINGS.control_dt_s)
    return Session(f"room-{task}-{seed}", scene)


def run_skill(session: Session, skill: str, dt: float = 0.2, limit_s: float = 40.0):
    """Start a skill and step until it ends; returns (final status, events seen)."""
    return run_to_end(session, skill, dt, limit_s)


def expert_for(session: Session) -> RoomExpert:
    info = session.info()
    return RoomExpert(info.task, **task_objects(info.task, info.instruction))


def kinds(events) -> list[str]:
    return [e.kind for e in events]


def teleport(scene, name: str, pos, quat=(1.0, 0.0, 0.0, 0.0)) -> None:
    """Put a movable object at ``pos`` (world frame), at rest."""
    body = scene._body[name]
    qadr = scene.model.jnt_qposadr[scene.model.body_jntadr[body]]
    vadr = scene.model.jnt_dofadr[scene.model.body_jntadr[body]]
    scene.data.qpos[qadr : qadr + 3] = pos
    scene.data.qpos[qadr + 3 : qadr + 7] = quat
    scene.data.qvel[vadr : vadr + 6] = 0.0
