"""The room expert through the sim service's HTTP API, a first-person frame every 0.2 s of sim time.

What ``doremi sim demo --task {obstacle_avoidance,move_box,prepare_food}`` and the room benchmark
run. Each 0.2 s tick steps the sim, fetches a frame (the VLM's input) and checks the running
step's constraints against ground truth; a violated constraint aborts the skill and the expert
re-plans (DoReMi with a perfect detector). ``monitor=False`` runs every skill to its end instead.
Without a sim URL the service runs in process (its real app and lifespan behind ASGI).
"""

import time
from pathlib import Path
from typing import Any

import httpx

from schemas.sim import CheckResponse
from schemas.tasks import TaskSpec
from services.sim.episode_client import (
    Ticks,
    against_service,
    create_session,
    frame_params,
    get_state,
    ok,
    save_snapshot,
    skill_record,
    start_skill,
    timing,
)
from services.sim.room_expert import RoomExpert, task_objects

FRAME_PERIOD_S = 0.2
TIME_LIMIT_S = 90.0  # the room tasks' episode limit (docs/design.md)
SNAPSHOT_SIZE = 448


async def run_room_episode(
    client: httpx.AsyncClient,
    spec: TaskSpec,
    *,
    frame_period_s: float = FRAME_PERIOD_S,
    frame_size: int = 224,
    frame_format: str = "jpeg",
    camera: str | None = None,
    time_limit_s: float = TIME_LIMIT_S,
    monitor: bool = True,
    snapshot_at_s: float | None = None,
    snapshot_dir: Path | None = None,
) -> dict[str, Any]:
    """One episode; returns success, times, realtime factor, skills, events, violations and frame stats."""
    wall_start = time.perf_counter()
    info = await create_session(client, spec)
    sid = info.session_id
    camera = camera or info.cameras[0]
    expert = RoomExpert(info.task, **task_objects(info.task, info.instruction))
    ticks = Ticks(client, sid, frame_period_s, frame_params(camera, frame_size, frame_format))
    skills: list[dict[str, Any]] = []
    violations = 0
    sim_time = info.sim_time_s
    snapshot_done = snapshot_at_s is None
    collided = False
    try:
        while sim_time < time_limit_s and not collided:
            step = expert.next_step(await get_state(client, sid))
            if step is None:
                break
            status = await start_skill(client, sid, step.skill)
            while status["state"] == "running" and sim_time < time_limit_s:
                stepped = await ticks.tick()
                sim_time = stepped.sim_time_s
                status = stepped.skill.model_dump()
                collided = collided or any(e.kind == "collision" for e in stepped.events)
                if not snapshot_done and sim_time >= snapshot_at_s:
                    await save_snapshot(
                        client, sid, info, snapshot_dir or Path("."), SNAPSHOT_SIZE, f"room_{info.task}"
                    )
                    snapshot_done = True
                if monitor and step.constraints and status["state"] == "running":
                    checked = CheckResponse.model_validate(
                        (
                            await ok(
                                await client.post(f"/v1/sessions/{sid}/check", json={"constraints": step.constraints})
                            )
                        ).json()
                    )
                    if not all(r.satisfied for r in checked.results):
                        violations += 1
                        aborted = (await ok(await client.post(f"/v1/sessions/{sid}/abort"))).json()
                        status = aborted["skill"]
            expert.observe(step.skill, status["state"])
            skills.append(skill_record(step.skill, status))
        final = await get_state(client, sid)
    finally:
        await client.delete(f"/v1/sessions/{sid}")
    return {
        **timing(info, spec, final.goal_satisfied and not collided, final.sim_time_s, wall_start),
        "camera": camera,
        **ticks.frame_stats(),
        "violations": violations,
        "skills": skills,
        "events": ticks.events,
    }


async def run_room_demo(spec: TaskSpec, sim_url: str | None = None, **kw: Any) -> dict[str, Any]:
    """Against ``sim_url`` if given, else against an in-process sim service."""
    return await against_service(run_room_episode, spec, sim_url, **kw)
