"""Episodes per detector core: how many realtime monitors one detector core answers at Δt = 0.2 s.

The committed compact detector runs as a real service process (uvicorn on loopback) pinned to one
CPU core with one thread, one with batching (``DETECTOR_MAX_BATCH=16``, window 5 ms) and one
without (``DETECTOR_MAX_BATCH=1``), both up at once on the same core and loaded in turn. For
N = 1, 2, 4, ... this process then runs N monitors at once against each,
each what a realtime DoReMi stacking episode's monitor sends: one real tabletop frame (JPEG, 224 px,
its own scene) with three constraints every Δt = 0.2 s on absolute deadlines, the phases of the N
monitors spread at random over the period (episodes start when they start). As in the realtime
clock (``orchestrator/clock.py``), a tick starts at its deadline or, after an overrun, at once;
the deadlines that passed while a tick waited for its answer are missed ticks, and so is a tick
the detector refused (503). Tick jitter is |Δ lateness| of a monitor's consecutive ticks, as
``benchmarks/orchestrator_realtime.py`` computes it.

An N is *held* with zero missed ticks and a jitter p99 ≤ 20 ms. Beside it, the detector process's
own CPU time per answered frame (``/proc/PID/stat``), which a shared machine's load does not
inflate, and the episodes a dedicated core would answer at that cost (Δt / CPU per frame). The sim, the planner and the
orchestrator's own work are not in the loop: this measures the detector core, which is what
admission control (``orchestrator/admission.py``) sizes.

    .venv/bin/python benchmarks/episodes_per_core.py [--counts 1,2,4,6,8,12,16] [--seconds 15] [--core 1]
"""

import argparse
import asyncio
import json
import math
import os
import platform
import random
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

PERIOD_S = 0.2
JITTER_P99_MAX_MS = 20.0
CONFIGS = {
    "batching": {"DETECTOR_MAX_BATCH": "16", "DETECTOR_BATCH_WINDOW_MS": "5"},
    "no batching": {"DETECTOR_MAX_BATCH": "1"},
}


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    k = (len(ordered) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(ordered) - 1)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (k - lo)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_detector(core: int, env_extra: dict[str, str], log_path: Path) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "DETECTOR_PORT": str(port),
        "DETECTOR_THREADS": "1",
        "DETECTOR_LOG_LEVEL": "warning",
        "OMP_NUM_THREADS": "1",
        **env_extra,
    }
    cmd = [
        "taskset",
        "-c",
        str(core),
        sys.executable,
        "-m",
        "services.common.serve",
        "services.detector.main:app_factory",
    ]
    process = subprocess.Popen(cmd, env=env, stdout=log_path.open("wb"), stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 180
    while True:
        assert process.poll() is None, log_path.read_text()[-2000:]
        try:
            ready = httpx.get(f"{url}/readyz", timeout=2)
            if ready.status_code == 200:
                return process, url
        except httpx.HTTPError:
            pass
        assert time.monotonic() < deadline, "the detector was not ready in 180 s"
        time.sleep(0.2)


async def monitor(client, frame: bytes, constraints: list[str], phase_s: float, t0: float, end: float, out: dict):
    request = json.dumps({"constraints": constraints, "scene": "tabletop"})
    k, previous = 0, None
    while (deadline := t0 + phase_s + k * PERIOD_S) < end:
        now = time.perf_counter()
        if now < deadline:
            await asyncio.sleep(deadline - now)
        started = time.perf_counter()
        lateness = started - deadline
        out["lateness"].append(lateness)
        if previous is not None:
            out["jitter"].append(abs(lateness - previous))
        previous = lateness
        try:
            response = await client.post(
                "/v1/detect", files={"frame": ("f.jpg", frame, "image/jpeg")}, data={"request": request}
            )
            ok = response.status_code == 200
        except httpx.HTTPError:
            ok = False
        done = time.perf_counter()
        out["ticks"] += 1
        out["missed"] += 0 if ok else 1
        if ok:
            out["latency"].append(done - started)
        passed = math.floor((done - t0 - phase_s) / PERIOD_S) - k  # deadlines after this one already gone
        if passed >= 1:
            out["missed"] += passed
            previous = None  # the schedule restarts after an overrun
        k += 1 + max(0, passed)


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (/proc/PID/stat), in seconds."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def run_count(url: str, pid: int, frames: list, n: int, seconds: float, rng: random.Random) -> dict:
    out = {"ticks": 0, "missed": 0, "lateness": [], "jitter": [], "latency": []}
    limits = httpx.Limits(max_connections=n + 4, max_keepalive_connections=n + 4)
    async with httpx.AsyncClient(base_url=url, limits=limits, timeout=5.0) as client:
        for frame, constraints in frames[:n]:  # connections opened and the question embeddings cached
            await client.post(
                "/v1/detect",
                files={"frame": ("f.jpg", frame, "image/jpeg")},
                data={"request": json.dumps({"constraints": constraints})},
            )
        t0 = time.perf_counter() + 0.1
        cpu_before = cpu_seconds(pid)
        await asyncio.gather(
            *(
                monitor(client, *frames[i % len(frames)], rng.uniform(0, PERIOD_S), t0, t0 + seconds, out)
                for i in range(n)
            )
        )
        cpu = cpu_seconds(pid) - cpu_before
    jitter_p99 = percentile(out["jitter"], 0.99) * 1000
    answered = len(out["latency"])
    return {
        "episodes": n,
        "ticks": out["ticks"],
        "missed": out["missed"],
        "missed_share": round(out["missed"] / max(1, out["ticks"] + out["missed"]), 3),
        "lateness_ms_p99": round(percentile(out["lateness"], 0.99) * 1000, 2),
        "jitter_ms_p50": round(percentile(out["jitter"], 0.5) * 1000, 2),
        "jitter_ms_p99": round(jitter_p99, 2),
        "answer_ms_p50": round(percentile(out["latency"], 0.5) * 1000, 2),
        "answer_ms_p99": round(percentile(out["latency"], 0.99) * 1000, 2),
        "held": out["missed"] == 0 and jitter_p99 <= JITTER_P99_MAX_MS,
        # the detector's own CPU per answered frame, whatever share of the core the machine left it
        "detector_cpu_ms_per_frame": round(cpu / answered * 1000, 2) if answered else None,
        "episodes_per_dedicated_core": round(1.0 / (cpu / answered) * PERIOD_S, 1) if answered and cpu else None,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="1,2,4,6,8,12,16")
    parser.add_argument("--seconds", type=float, default=15.0, help="seconds each N runs")
    parser.add_argument("--core", type=int, default=1, help="the CPU core the detector is pinned to")
    parser.add_argument("--configs", default=",".join(CONFIGS), help="batching, no batching")
    args = parser.parse_args()
    from benchmarks.sim_frames import stacking_frames
    from services.detector.frames import encode_frame

    counts = [int(c) for c in args.counts.split(",")]
    frames = [(encode_frame(rgb, "jpeg", 90), constraints) for rgb, constraints in stacking_frames(max(counts))]
    log_dir = ROOT / ".doremi" / "bench"
    log_dir.mkdir(parents=True, exist_ok=True)
    names = args.configs.split(",")
    # Both detectors up at once on the same core, taking turns N by N: the idle one costs nothing,
    # and a shared machine's changing load falls on both alike.
    detectors = {}
    try:
        for name in names:
            log_path = log_dir / f"detector-{name.replace(' ', '-')}.log"
            detectors[name] = start_detector(args.core, CONFIGS[name], log_path)
            ready = httpx.get(f"{detectors[name][1]}/readyz").json()
            print(json.dumps({"config": name, "frames_per_s_at_load": ready.get("frames_per_s")}), flush=True)
        rng = random.Random(0)
        rows: dict[str, list[dict]] = {name: [] for name in names}
        for n in counts:
            for name in names:
                process, url = detectors[name]
                row = {"config": name, **asyncio.run(run_count(url, process.pid, frames, n, args.seconds, rng))}
                row["load_average_1m"] = round(os.getloadavg()[0], 2)
                rows[name].append(row)
                print(json.dumps(row), flush=True)
    finally:
        for process, _ in detectors.values():
            process.terminate()
            process.wait(20)
    summary = {name: {"held": max([r["episodes"] for r in rows[name] if r["held"]], default=0)} for name in names}
    print(
        json.dumps(
            {
                "held_episodes": {name: s["held"] for name, s in summary.items()},
                "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                "core": args.core,
            }
        )
    )


if __name__ == "__main__":
    main()
