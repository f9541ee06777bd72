"""What the sim benchmarks share: a real uvicorn sim service on loopback, CPU seconds, latency summaries.

Imported by ``sim_realtime.py`` and ``sim_room.py``; not a benchmark itself.
"""

import asyncio
import os
import statistics
import subprocess
import sys
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def summary(name: str, values: list[float], unit: str = "ms") -> str:
    return (
        f"{name}: p50 {pct(values, 50):.2f} {unit}, p99 {pct(values, 99):.2f} {unit}, "
        f"mean {statistics.fmean(values):.2f} {unit} (n={len(values)})"
    )


async def wait_ready(url: str, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    async with httpx.AsyncClient(base_url=url) as client:
        while time.monotonic() < deadline:
            try:
                if (await client.get("/readyz")).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            await asyncio.sleep(0.2)
    raise RuntimeError(f"sim service at {url} did not become ready")


@asynccontextmanager
async def sim_server(port: int) -> AsyncIterator[tuple[str, int]]:
    """A ready sim service (uvicorn, ``SIM_THREADS=1``: one thread per library) → (its URL, its pid)."""
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "osmesa"), "SIM_PORT": str(port), "SIM_THREADS": "1"}
    server = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "uvicorn",
            "--factory",
            "services.sim.main:app_factory",
            "--port",
            str(port),
            "--log-level",
            "warning",
        ],
        cwd=ROOT,
        env=env,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        await wait_ready(url)
        yield url, server.pid
    finally:
        server.terminate()
        server.wait(timeout=10)
