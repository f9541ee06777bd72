"""The scripted expert run through the sim service's HTTP API, with a frame every 0.2 s of sim time.

What ``doremi sim demo`` (tabletop and room tasks) and the sim benchmarks run: the loop of
``services.sim.runner`` over HTTP. Each 0.2 s tick steps the sim and fetches a frame (the VLM's
input, paper 4.3); a room step's constraints are checked against ground truth and a violated one
aborts the skill, so the expert re-plans (DoReMi with a perfect detector); ``monitor=False`` runs
every skill to its end instead. A collision ends the episode (5.2.1). The episode's time limit
is the one the sim publishes for the scene (``SessionInfo.time_limit_s``) unless one is given.
Without a sim URL the service runs in process (its real app and lifespan behind ASGI), so the
demo needs no server.
"""

import time
from pathlib import Path
from typing import Any

import httpx

from schemas.sim import SessionInfo
from schemas.tasks import TaskSpec
from services.sim.episode_client import (
    Ticks,
    abort,
    against_service,
    check,
    create_session,
    frame_params,
    get_state,
    save_snapshot,
    start_skill,
    timing,
)
from services.sim.experts import expert_for
from services.sim.runner import FRAME_PERIOD_S, skill_record

ROOM_SNAPSHOT_SIZE = 448


async def run_expert_episode(
    client: httpx.AsyncClient,
    spec: TaskSpec,
    *,
    frame_period_s: float = FRAME_PERIOD_S,
    frame_size: int = 224,
    frame_format: str = "jpeg",
    camera: str | None = None,
    time_limit_s: float | None = None,
    monitor: bool = True,
    snapshot_at_s: float | None = None,
    snapshot_dir: Path | None = None,
) -> dict[str, Any]:
    """One episode of the scene's expert; returns success, times, realtime factor, skills, events and frame stats.

    ``camera``: default the scene's first (tabletop 'front', room 'first_person'). A constrained
    expert's (the room's) result also names the camera and counts the violations.
    """
    wall_start = time.perf_counter()
    info = await create_session(client, spec)
    sid = info.session_id
    camera = camera or info.cameras[0]
    limit = time_limit_s or info.time_limit_s
    expert = expert_for(info)
    ticks = Ticks(client, sid, frame_period_s, frame_params(camera, frame_size, frame_format))
    skills: list[dict[str, Any]] = []
    violations = 0
    sim_time = info.sim_time_s
    snapshot_done = snapshot_at_s is None
    collided = False
    try:
        while sim_time < limit and not collided:
            step = expert.next_step(await get_state(client, sid))
            if step is None:
                break
            status = await start_skill(client, sid, step.skill)
            while status.state == "running" and sim_time < limit:
                stepped = await ticks.tick()
                sim_time = stepped.sim_time_s
                status = stepped.skill
                collided = collided or any(e.kind == "collision" for e in stepped.events)
                if not snapshot_done and sim_time >= snapshot_at_s:
                    size, stem = _snapshot_naming(info, frame_size)
                    await save_snapshot(client, sid, info, snapshot_dir or Path("."), size, stem)
                    snapshot_done = True
                if monitor and step.constraints and status.state == "running":
                    if not all(r.satisfied for r in (await check(client, sid, step.constraints)).results):
                        violations += 1
                        status = (await abort(client, sid)).skill
            expert.observe(step.skill, status.state)
            skills.append(skill_record(step.skill, status))
        final = await get_state(client, sid)
    finally:
        await client.delete(f"/v1/sessions/{sid}")
    result = timing(info, spec, final.goal_satisfied and not collided, final.sim_time_s, wall_start)
    if expert.constrained:
        result["camera"] = camera
    result |= ticks.frame_stats()
    if expert.constrained:
        result["violations"] = violations
    return result | {"skills": skills, "events": ticks.events}


def _snapshot_naming(info: SessionInfo, frame_size: int) -> tuple[int, str]:
    """Size and file stem of a snapshot (``<stem>_<camera>.png``, as in docs/frames): the tabletop's at the
    frame size named by the scene, the room's at 448 px named by the task."""
    if info.scene == "room":
        return ROOM_SNAPSHOT_SIZE, f"room_{info.task}"
    return frame_size, info.scene


async def run_demo(spec: TaskSpec, sim_url: str | None = None, **kw: Any) -> dict[str, Any]:
    """Against ``sim_url`` if given, else against an in-process sim service."""
    return await against_service(run_expert_episode, spec, sim_url, **kw)
