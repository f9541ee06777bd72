"""Sim service benchmark, room scene: realtime factor with the first-person camera at 5 Hz.

A real uvicorn process serves the sim on loopback (``SIM_THREADS=1``: one thread per library,
llvmpipe included). The room expert runs each task through the HTTP API exactly as the
orchestrator's loop does: step 0.2 s, fetch one 224×224 JPEG first-person frame (the VLM's
input), check the step's constraints against ground truth, abort and re-plan on a violation.
Reported per task: success, sim time, realtime factor by wall clock and by CPU time (server
alone, and server plus client on one core), frame and step call latencies; then the physics,
skills and ground truth alone (a ``Session`` driven in process, no frames, no HTTP).

    .venv/bin/python benchmarks/sim_room.py [--episodes 5] [--port 8194] [--frames docs/frames]
"""

import argparse
import asyncio
import os
import platform
import statistics
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "osmesa")

from benchmarks.sim_server import process_cpu_s, sim_server, summary  # noqa: E402
from schemas.tasks import Disturbances, TaskParams, TaskSpec  # noqa: E402
from services.sim.config import SimSettings  # noqa: E402
from services.sim.demo import run_expert_episode  # noqa: E402
from services.sim.runner import run_episode  # noqa: E402
from services.sim.scenes.room import RoomScene  # noqa: E402
from services.sim.session import Session  # noqa: E402

# When to save the frames of both cameras (docs/frames): carrying the box, reaching for a food,
# facing a fresh obstacle.
SNAPSHOT_AT_S = {"move_box": 7.0, "prepare_food": 6.0, "obstacle_avoidance": 4.8}


def spec_for(task: str, seed: int) -> TaskSpec:
    if task == "prepare_food":
        return TaskSpec(task=task, seed=seed, params=TaskParams(foods=["apple", "banana", "lemon"]))
    if task == "obstacle_avoidance":
        return TaskSpec(task=task, seed=seed, disturbances=Disturbances(obstacle_density=0.6))
    return TaskSpec(task=task, seed=seed)


async def over_http(url: str, server_pid: int, tasks: list[str], episodes: int, frames: Path | None) -> None:
    async with httpx.AsyncClient(base_url=url, timeout=60.0) as client:
        for task in tasks:
            server0, client0 = process_cpu_s(server_pid), time.process_time()
            results = []
            for seed in range(episodes):
                snapshot = SNAPSHOT_AT_S[task] if frames is not None and seed == 0 else None
                results.append(
                    await run_expert_episode(client, spec_for(task, seed), snapshot_at_s=snapshot, snapshot_dir=frames)
                )
            server_cpu = process_cpu_s(server_pid) - server0
            client_cpu = time.process_time() - client0
            sim = sum(r["sim_time_s"] for r in results)
            rtf = [r["realtime_factor"] for r in results]
            print(f"\n{task} over loopback HTTP, 224x224 JPEG first-person frame + ground-truth check every 0.2 s:")
            print(
                f"  success {sum(r['success'] for r in results)}/{len(results)}; sim time mean "
                f"{statistics.fmean(r['sim_time_s'] for r in results):.1f} s; violations (re-plans) "
                f"{sum(r['violations'] for r in results)}"
            )
            print(
                f"  realtime factor (wall): median {statistics.median(rtf):.1f}x, "
                f"min {min(rtf):.1f}x, max {max(rtf):.1f}x"
            )
            print(
                f"  CPU: server {server_cpu:.2f} s, client {client_cpu:.2f} s for {sim:.1f} s of sim time -> "
                f"{sim / server_cpu:.1f}x per server core, "
                f"{sim / (server_cpu + client_cpu):.1f}x server and client on one core"
            )
            print("  " + summary("frame call", [m for r in results for m in r["frame_ms"]]))
            print("  " + summary("step call (0.2 s)", [m for r in results for m in r["step_ms"]]))
            print(f"  load average now: {os.getloadavg()[0]:.1f}")


def in_process(tasks: list[str], episodes: int) -> None:
    settings = SimSettings()
    print("\nIn process (Session driven directly: physics, skills, ground truth; no frames, no HTTP):")
    for task in tasks:
        cpu0, sim = time.process_time(), 0.0
        for seed in range(episodes):
            spec = spec_for(task, seed)
            session = Session(
                "bench", RoomScene(spec, physics_dt=settings.physics_dt_s, control_dt=settings.control_dt_s)
            )
            sim += run_episode(session).sim_time_s
        cpu = time.process_time() - cpu0
        print(f"  {task}: {sim:.1f} s of sim time in {cpu:.2f} CPU s -> {sim / cpu:.1f}x real time on one core")


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--port", type=int, default=8194)
    parser.add_argument("--tasks", default="move_box,prepare_food,obstacle_avoidance")
    parser.add_argument("--frames", type=Path, help="save both cameras' frames of each task's first episode here")
    args = parser.parse_args()
    tasks = [t.strip() for t in args.tasks.split(",") if t.strip()]

    print(
        f"date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; python {platform.python_version()}; "
        f"cpus: {os.cpu_count()}; MUJOCO_GL={os.environ['MUJOCO_GL']}; load average {os.getloadavg()[0]:.1f}"
    )
    async with sim_server(args.port) as (url, server_pid):
        await over_http(url, server_pid, tasks, args.episodes, args.frames)
    in_process(tasks, args.episodes)


if __name__ == "__main__":
    asyncio.run(main())
