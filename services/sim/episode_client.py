"""The HTTP demo's transport: one session's calls, the per-tick step + frame, snapshots, timing.

``demo.py`` runs the scripted expert's loop (the one ``runner.py`` runs in process) through
these calls; this module is the rest of an episode over the sim API.
"""

import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from schemas.sim import AbortResponse, CheckResponse, SessionInfo, SkillStatus, StateResponse, StepResponse
from schemas.tasks import TaskSpec


async def ok(response: httpx.Response) -> httpx.Response:
    """The response, or a RuntimeError naming the call and the problem the service answered."""
    if response.status_code >= 400:
        raise RuntimeError(
            f"{response.request.method} {response.request.url.path} → {response.status_code}: {response.text}"
        )
    return response


async def create_session(client: httpx.AsyncClient, spec: TaskSpec) -> SessionInfo:
    created = await ok(await client.post("/v1/sessions", json=spec.model_dump(mode="json", exclude_none=True)))
    return SessionInfo.model_validate(created.json())


async def get_state(client: httpx.AsyncClient, sid: str) -> StateResponse:
    return StateResponse.model_validate((await ok(await client.get(f"/v1/sessions/{sid}/state"))).json())


async def start_skill(client: httpx.AsyncClient, sid: str, skill: str) -> SkillStatus:
    return SkillStatus.model_validate(
        (await ok(await client.post(f"/v1/sessions/{sid}/skill", json={"skill": skill}))).json()
    )


async def check(client: httpx.AsyncClient, sid: str, constraints: list[str]) -> CheckResponse:
    response = await ok(await client.post(f"/v1/sessions/{sid}/check", json={"constraints": constraints}))
    return CheckResponse.model_validate(response.json())


async def abort(client: httpx.AsyncClient, sid: str) -> AbortResponse:
    return AbortResponse.model_validate((await ok(await client.post(f"/v1/sessions/{sid}/abort"))).json())


@dataclass
class Ticks:
    """Steps the session one frame period at a time, fetching a frame after each step (the VLM's input)."""

    client: httpx.AsyncClient
    sid: str
    frame_period_s: float
    frame_params: dict[str, Any]
    events: list[dict[str, Any]] = field(default_factory=list)
    frame_ms: list[float] = field(default_factory=list)
    step_ms: list[float] = field(default_factory=list)
    frame_bytes: int = 0

    async def tick(self) -> StepResponse:
        """One step then one frame; records their latencies and the step's events (less skill_started)."""
        t0 = time.perf_counter()
        step = StepResponse.model_validate(
            (
                await ok(await self.client.post(f"/v1/sessions/{self.sid}/step", json={"dt_s": self.frame_period_s}))
            ).json()
        )
        self.step_ms.append((time.perf_counter() - t0) * 1000)
        self.events += [e.model_dump(mode="json") for e in step.events if e.kind != "skill_started"]
        t0 = time.perf_counter()
        image = (await ok(await self.client.get(f"/v1/sessions/{self.sid}/frame", params=self.frame_params))).content
        self.frame_ms.append((time.perf_counter() - t0) * 1000)
        self.frame_bytes += len(image)
        return step

    def frame_stats(self) -> dict[str, Any]:
        return {
            "frames": len(self.frame_ms),
            "mean_frame_bytes": int(self.frame_bytes / len(self.frame_ms)) if self.frame_ms else 0,
            "frame_ms": self.frame_ms,
            "step_ms": self.step_ms,
        }


def frame_params(camera: str, size: int, frame_format: str) -> dict[str, Any]:
    return {"camera": camera, "width": size, "height": size, "format": frame_format}


def timing(info: SessionInfo, spec: TaskSpec, success: bool, sim_time_s: float, wall_start: float) -> dict[str, Any]:
    """The head of an episode's result: task, instruction, seed, success, sim and wall time, realtime factor."""
    wall = time.perf_counter() - wall_start
    return {
        "task": info.task,
        "instruction": info.instruction,
        "seed": spec.seed,
        "success": success,
        "sim_time_s": round(sim_time_s, 6),
        "wall_time_s": round(wall, 4),
        "realtime_factor": round(sim_time_s / wall, 2) if wall > 0 else None,
    }


async def save_snapshot(
    client: httpx.AsyncClient, sid: str, info: SessionInfo, directory: Path, size: int, stem: str
) -> None:
    """One PNG per camera, named ``<stem>_<camera>.png``."""
    directory.mkdir(parents=True, exist_ok=True)
    for camera in info.cameras:
        image = (
            await ok(await client.get(f"/v1/sessions/{sid}/frame", params=frame_params(camera, size, "png")))
        ).content
        (directory / f"{stem}_{camera}.png").write_bytes(image)


Episode = Callable[..., Awaitable[dict[str, Any]]]


async def against_service(episode: Episode, spec: TaskSpec, sim_url: str | None, **kw: Any) -> dict[str, Any]:
    """Run ``episode(client, spec, **kw)`` against ``sim_url`` if given, else an in-process sim service."""
    if sim_url:
        from services.common.auth import client_headers

        async with httpx.AsyncClient(base_url=sim_url, timeout=30.0, headers=client_headers()) as client:
            return await episode(client, spec, **kw)
    from services.common.testing import running_app
    from services.sim.config import SimSettings
    from services.sim.main import create_app

    async with running_app(create_app(SimSettings())) as client:
        return await episode(client, spec, **kw)
