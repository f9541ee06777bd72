"""Sim service benchmark: realtime factor of a 3-block stack through the HTTP API, frame and step costs.

A real uvicorn process serves the sim on loopback with one thread per library (the service's
default), and the scripted expert stacks three blocks with one 224×224 JPEG front frame every
0.2 s of sim time, as the orchestrator's monitor asks for them. Reported:

- realtime factor per episode (sim time / wall time, session creation included);
- frame call latency p50/p99 (render + encode + HTTP) at 224×224, JPEG and PNG, both cameras;
- step call overhead: the latency of a one-physics-step call (the fixed cost of a step request);
- the same episode in process (ASGI transport, no sockets) for comparison.

    .venv/bin/python benchmarks/sim_realtime.py [--episodes 10] [--port 8193]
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

from benchmarks.sim_server import process_cpu_s, sim_server, summary  # noqa: E402
from schemas.tasks import TaskParams, TaskSpec  # noqa: E402
from services.sim.demo import run_demo, run_expert_episode  # noqa: E402


def stack_spec(seed: int) -> TaskSpec:
    return TaskSpec(task="stack_in_order", params=TaskParams(blocks=["blue", "red", "green"]), seed=seed)


async def frame_latencies(client: httpx.AsyncClient, n: int) -> dict[str, list[float]]:
    created = (await client.post("/v1/sessions", json=stack_spec(0).model_dump(mode="json", exclude_none=True))).json()
    sid = created["session_id"]
    out: dict[str, list[float]] = {}
    try:
        await client.post(f"/v1/sessions/{sid}/skill", json={"skill": "Pick the red block"})
        await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 1.4})
        for camera in ("front", "wrist"):
            for fmt in ("jpeg", "png"):
                params = {"camera": camera, "width": 224, "height": 224, "format": fmt}
                await client.get(f"/v1/sessions/{sid}/frame", params=params)
                samples = []
                for _ in range(n):
                    t0 = time.perf_counter()
                    r = await client.get(f"/v1/sessions/{sid}/frame", params=params)
                    samples.append((time.perf_counter() - t0) * 1000)
                    r.raise_for_status()
                out[f"frame {camera} {fmt} 224x224"] = samples
        samples = []
        for _ in range(n):
            t0 = time.perf_counter()
            (await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 0.002})).raise_for_status()
            samples.append((time.perf_counter() - t0) * 1000)
        out["step call, 1 physics step (overhead)"] = samples
        samples = []
        for _ in range(n):
            t0 = time.perf_counter()
            (await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 0.2})).raise_for_status()
            samples.append((time.perf_counter() - t0) * 1000)
        out["step call, 0.2 s of sim time (100 physics steps)"] = samples
    finally:
        await client.delete(f"/v1/sessions/{sid}")
    return out


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--port", type=int, default=8193)
    args = parser.parse_args()

    print(
        f"date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; python {platform.python_version()}; "
        f"cpus: {os.cpu_count()}; MUJOCO_GL={os.environ.get('MUJOCO_GL', 'osmesa')}"
    )
    async with sim_server(args.port) as (url, server_pid):
        results = []
        async with httpx.AsyncClient(base_url=url, timeout=60.0) as client:
            server_cpu0, client_cpu0 = process_cpu_s(server_pid), time.process_time()
            for seed in range(args.episodes):
                results.append(await run_expert_episode(client, stack_spec(seed)))
            server_cpu = process_cpu_s(server_pid) - server_cpu0
            client_cpu = time.process_time() - client_cpu0
            latencies = await frame_latencies(client, args.samples)

    rtf = [r["realtime_factor"] for r in results]
    print("\n3-block stack over loopback HTTP (uvicorn, 1 thread), one 224x224 JPEG front frame every 0.2 s sim:")
    print(
        f"  success {sum(r['success'] for r in results)}/{len(results)}; "
        f"sim time mean {statistics.fmean(r['sim_time_s'] for r in results):.2f} s"
    )
    print(f"  realtime factor (wall): median {statistics.median(rtf):.1f}x, min {min(rtf):.1f}x, max {max(rtf):.1f}x")
    total_sim = sum(r["sim_time_s"] for r in results)
    print(
        f"  CPU time: server {server_cpu:.2f} s, client {client_cpu:.2f} s for {total_sim:.1f} s of sim time -> "
        f"{total_sim / server_cpu:.1f}x real time per server core, "
        f"{total_sim / (server_cpu + client_cpu):.1f}x for server and client on one core"
    )
    print(f"  load average during the run: {os.getloadavg()[0]:.1f}")
    print("  " + summary("frame call during episodes", [m for r in results for m in r["frame_ms"]]))
    print("  " + summary("step call (0.2 s) during episodes", [m for r in results for m in r["step_ms"]]))
    print("\nIsolated calls on one session (loopback HTTP):")
    for name, samples in latencies.items():
        print("  " + summary(name, samples))

    in_process = [await run_demo(stack_spec(seed)) for seed in range(min(3, args.episodes))]
    rtf_ip = [r["realtime_factor"] for r in in_process]
    print(
        f"\nIn process (ASGI transport, no sockets), same episodes: "
        f"realtime factor median {statistics.median(rtf_ip):.1f}x"
    )


if __name__ == "__main__":
    asyncio.run(main())
