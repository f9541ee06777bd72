"""The scripted expert run through the sim service's HTTP API, with a frame every 0.2 s of sim time.

Used by ``doremi sim demo`` and the realtime benchmark. Without a sim URL the service runs in
process (its real app and lifespan behind an ASGI transport), so the demo needs no server.
"""

import time
from pathlib import Path
from typing import Any

import httpx

from schemas.sim import SessionInfo, StateResponse, StepResponse
from schemas.tasks import TaskSpec
from services.sim.expert import next_skill, task_blocks

FRAME_PERIOD_S = 0.2


async def _ok(response: httpx.Response) -> httpx.Response:
    if response.status_code >= 400:
        raise RuntimeError(f"{response.request.method} {response.request.url.path} → {response.status_code}: {response.text}")
    return response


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
    created = await _ok(await client.post("/v1/sessions", json=spec.model_dump(mode="json", exclude_none=True)))
    info = SessionInfo.model_validate(created.json())
    sid = info.session_id
    blocks = task_blocks(info.task, info.instruction)
    events: list[dict[str, Any]] = []
    skills: list[dict[str, Any]] = []
    frame_ms: list[float] = []
    step_ms: list[float] = []
    frame_bytes = 0
    sim_time = info.sim_time_s
    snapshot_done = snapshot_at_s is None
    try:
        while sim_time < time_limit_s:
            state = StateResponse.model_validate((await _ok(await client.get(f"/v1/sessions/{sid}/state"))).json())
            skill = next_skill(info.task, blocks, state)
            if skill is None:
                break
            status = (await _ok(await client.post(f"/v1/sessions/{sid}/skill", json={"skill": skill}))).json()
            while status["state"] == "running" and sim_time < time_limit_s:
                t0 = time.perf_counter()
                step = StepResponse.model_validate(
                    (await _ok(await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": frame_period_s}))).json()
                )
                step_ms.append((time.perf_counter() - t0) * 1000)
                sim_time = step.sim_time_s
                status = step.skill.model_dump()
                events += [e.model_dump(mode="json") for e in step.events if e.kind != "skill_started"]
                t0 = time.perf_counter()
                params = {"camera": camera, "width": frame_size, "height": frame_size, "format": frame_format}
                image = (await _ok(await client.get(f"/v1/sessions/{sid}/frame", params=params))).content
                frame_ms.append((time.perf_counter() - t0) * 1000)
                frame_bytes += len(image)
                if not snapshot_done and sim_time >= snapshot_at_s:
                    await _snapshot(client, sid, info, snapshot_dir or Path("."), frame_size)
                    snapshot_done = True
            skills.append({"skill": skill, "state": status["state"], "reason": status.get("reason"), "ended_at_s": status.get("ended_at_s")})
        final = StateResponse.model_validate((await _ok(await client.get(f"/v1/sessions/{sid}/state"))).json())
    finally:
        await client.delete(f"/v1/sessions/{sid}")
    wall = time.perf_counter() - wall_start
    return {
        "task": info.task,
        "instruction": info.instruction,
        "seed": spec.seed,
        "success": final.goal_satisfied,
        "sim_time_s": round(final.sim_time_s, 6),
        "wall_time_s": round(wall, 4),
        "realtime_factor": round(final.sim_time_s / wall, 2) if wall > 0 else None,
        "frames": len(frame_ms),
        "mean_frame_bytes": int(frame_bytes / len(frame_ms)) if frame_ms else 0,
        "frame_ms": frame_ms,
        "step_ms": step_ms,
        "skills": skills,
        "events": events,
    }


async def _snapshot(client: httpx.AsyncClient, sid: str, info: SessionInfo, directory: Path, size: int) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for camera in info.cameras:
        params = {"camera": camera, "width": size, "height": size, "format": "png"}
        image = (await _ok(await client.get(f"/v1/sessions/{sid}/frame", params=params))).content
        (directory / f"{info.scene}_{camera}.png").write_bytes(image)


async def run_demo(spec: TaskSpec, sim_url: str | None = None, **kw: Any) -> dict[str, Any]:
    """Against ``sim_url`` if given, else against an in-process sim service."""
    if sim_url:
        async with httpx.AsyncClient(base_url=sim_url, timeout=30.0) as client:
            return await run_expert_episode(client, spec, **kw)
    from services.common.testing import running_app
    from services.sim.config import SimSettings
    from services.sim.main import create_app

    async with running_app(create_app(SimSettings())) as client:
        return await run_expert_episode(client, spec, **kw)
