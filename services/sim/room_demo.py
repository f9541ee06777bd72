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

from schemas.sim import CheckResponse, SessionInfo, StateResponse, StepResponse
from schemas.tasks import TaskSpec
from services.sim.room_expert import RoomExpert, task_objects

FRAME_PERIOD_S = 0.2
TIME_LIMIT_S = 90.0  # the room tasks' episode limit (DESIGN.md)


async def _ok(response: httpx.Response) -> httpx.Response:
    if response.status_code >= 400:
        raise RuntimeError(f"{response.request.method} {response.request.url.path} → {response.status_code}: {response.text}")
    return response


async def _state(client: httpx.AsyncClient, sid: str) -> StateResponse:
    return StateResponse.model_validate((await _ok(await client.get(f"/v1/sessions/{sid}/state"))).json())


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
    created = await _ok(await client.post("/v1/sessions", json=spec.model_dump(mode="json", exclude_none=True)))
    info = SessionInfo.model_validate(created.json())
    sid = info.session_id
    camera = camera or info.cameras[0]
    expert = RoomExpert(info.task, **task_objects(info.task, info.instruction))
    events: list[dict[str, Any]] = []
    skills: list[dict[str, Any]] = []
    frame_ms: list[float] = []
    step_ms: list[float] = []
    frame_bytes = 0
    violations = 0
    sim_time = info.sim_time_s
    snapshot_done = snapshot_at_s is None
    collided = False
    try:
        while sim_time < time_limit_s and not collided:
            step = expert.next_step(await _state(client, sid))
            if step is None:
                break
            status = (await _ok(await client.post(f"/v1/sessions/{sid}/skill", json={"skill": step.skill}))).json()
            while status["state"] == "running" and sim_time < time_limit_s:
                t0 = time.perf_counter()
                stepped = StepResponse.model_validate(
                    (await _ok(await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": frame_period_s}))).json()
                )
                step_ms.append((time.perf_counter() - t0) * 1000)
                sim_time = stepped.sim_time_s
                status = stepped.skill.model_dump()
                events += [e.model_dump(mode="json") for e in stepped.events if e.kind != "skill_started"]
                collided = collided or any(e.kind == "collision" for e in stepped.events)
                t0 = time.perf_counter()
                params = {"camera": camera, "width": frame_size, "height": frame_size, "format": frame_format}
                image = (await _ok(await client.get(f"/v1/sessions/{sid}/frame", params=params))).content
                frame_ms.append((time.perf_counter() - t0) * 1000)
                frame_bytes += len(image)
                if not snapshot_done and sim_time >= snapshot_at_s:
                    await _snapshot(client, sid, info, snapshot_dir or Path("."))
                    snapshot_done = True
                if monitor and step.constraints and status["state"] == "running":
                    checked = CheckResponse.model_validate(
                        (await _ok(await client.post(f"/v1/sessions/{sid}/check", json={"constraints": step.constraints}))).json()
                    )
                    if not all(r.satisfied for r in checked.results):
                        violations += 1
                        aborted = (await _ok(await client.post(f"/v1/sessions/{sid}/abort"))).json()
                        status = aborted["skill"]
            expert.observe(step.skill, status["state"])
            skills.append({"skill": step.skill, "state": status["state"], "reason": status.get("reason"),
                           "ended_at_s": status.get("ended_at_s")})
        final = await _state(client, sid)
    finally:
        await client.delete(f"/v1/sessions/{sid}")
    wall = time.perf_counter() - wall_start
    return {
        "task": info.task,
        "instruction": info.instruction,
        "seed": spec.seed,
        "success": final.goal_satisfied and not collided,
        "sim_time_s": round(final.sim_time_s, 6),
        "wall_time_s": round(wall, 4),
        "realtime_factor": round(final.sim_time_s / wall, 2) if wall > 0 else None,
        "camera": camera,
        "frames": len(frame_ms),
        "mean_frame_bytes": int(frame_bytes / len(frame_ms)) if frame_ms else 0,
        "frame_ms": frame_ms,
        "step_ms": step_ms,
        "violations": violations,
        "skills": skills,
        "events": events,
    }


async def _snapshot(client: httpx.AsyncClient, sid: str, info: SessionInfo, directory: Path, size: int = 448) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for camera in info.cameras:
        params = {"camera": camera, "width": size, "height": size, "format": "png"}
        image = (await _ok(await client.get(f"/v1/sessions/{sid}/frame", params=params))).content
        (directory / f"room_{info.task}_{camera}.png").write_bytes(image)


async def run_room_demo(spec: TaskSpec, sim_url: str | None = None, **kw: Any) -> dict[str, Any]:
    """Against ``sim_url`` if given, else against an in-process sim service."""
    if sim_url:
        async with httpx.AsyncClient(base_url=sim_url, timeout=30.0) as client:
            return await run_room_episode(client, spec, **kw)
    from services.common.testing import running_app
    from services.sim.config import SimSettings
    from services.sim.main import create_app

    async with running_app(create_app(SimSettings())) as client:
        return await run_room_episode(client, spec, **kw)
