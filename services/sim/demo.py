"""The scripted expert run through the sim service's HTTP API, with a frame every 0.2 s of sim time.

Used by ``doremi sim demo`` and the realtime benchmark. Without a sim URL the service runs in
process (its real app and lifespan behind an ASGI transport), so the demo needs no server.
"""

import time
from pathlib import Path
from typing import Any

import httpx

from schemas.tasks import TaskSpec
from services.sim.episode_client import (
    Ticks,
    against_service,
    create_session,
    frame_params,
    get_state,
    save_snapshot,
    skill_record,
    start_skill,
    timing,
)
from services.sim.expert import next_skill, task_blocks

FRAME_PERIOD_S = 0.2


async def run_expert_episode(
    client: httpx.AsyncClient,
    spec: TaskSpec,
    *,
    frame_period_s: float = FRAME_PERIOD_S,
    frame_size: int = 224,
    frame_format: str = "jpeg",
    camera: str = "front",
    time_limit_s: float = 20.0,
    snapshot_at_s: float | None = None,
    snapshot_dir: Path | None = None,
) -> dict[str, Any]:
    """One episode of the expert; returns success, times, realtime factor, events and frame stats."""
    wall_start = time.perf_counter()
    info = await create_session(client, spec)
    sid = info.session_id
    blocks = task_blocks(info.task, info.instruction)
    ticks = Ticks(client, sid, frame_period_s, frame_params(camera, frame_size, frame_format))
    skills: list[dict[str, Any]] = []
    sim_time = info.sim_time_s
    snapshot_done = snapshot_at_s is None
    try:
        while sim_time < time_limit_s:
            skill = next_skill(info.task, blocks, await get_state(client, sid))
            if skill is None:
                break
            status = await start_skill(client, sid, skill)
            while status["state"] == "running" and sim_time < time_limit_s:
                step = await ticks.tick()
                sim_time = step.sim_time_s
                status = step.skill.model_dump()
                if not snapshot_done and sim_time >= snapshot_at_s:
                    await save_snapshot(client, sid, info, snapshot_dir or Path("."), frame_size, info.scene)
                    snapshot_done = True
            skills.append(skill_record(skill, status))
        final = await get_state(client, sid)
    finally:
        await client.delete(f"/v1/sessions/{sid}")
    return {
        **timing(info, spec, final.goal_satisfied, final.sim_time_s, wall_start),
        **ticks.frame_stats(),
        "skills": skills,
        "events": ticks.events,
    }


async def run_demo(spec: TaskSpec, sim_url: str | None = None, **kw: Any) -> dict[str, Any]:
    """Against ``sim_url`` if given, else against an in-process sim service."""
    return await against_service(run_expert_episode, spec, sim_url, **kw)
