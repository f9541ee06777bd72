"""/v1/detect latency over HTTP on loopback: p50/p99 for 1 and 4 constraints per frame.

Starts the detector service as a real uvicorn process pinned to one CPU core with one thread
(``DETECTOR_THREADS=1``), sends sim-like 224×224 JPEG frames, and reports the client-side round
trip and the server's own ``latency_ms`` (decode + forward). The tiny random BLIP-2 (the test
checkpoint) is measured the same way, for reference only: it says nothing of a real BLIP-2.

    .venv/bin/python benchmarks/detector_latency.py [--requests 300] [--backends compact,blip2-tiny]
                                                    [--model DIR --frames data/detector-2view/frames/test]
                                                    [--scene room]

``--model`` measures other compact weights than the committed ones; ``--frames`` takes the sim
frames from another dataset (a two-view model needs its 448×224 front+wrist frames). ``--scene room``
asks a room monitor's constraints of the committed room test frames, with ``scene: room`` in the
request, so the service answers with its room weights.
"""

import argparse
import json
import os
import platform
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.detector.frames import encode_frame  # noqa: E402

CONSTRAINTS = {
    "tabletop": [
        "The robot is holding red block",
        "The blue block is on the green block",
        "The yellow block is not in the fixture",
        "red block on the table",
    ],
    "room": [
        "The robot is holding the apple",
        "The banana is on the plate",
        "There is no obstacle in the front",
        "The red box is not on place B",
    ],
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sample_frames(n: int, data: Path = ROOT / "data" / "detector" / "frames" / "test") -> list[bytes]:
    files = sorted(data.glob("*.jpg"))[:n] if data.is_dir() else []
    if files:
        return [f.read_bytes() for f in files]
    rng = np.random.default_rng(0)
    return [encode_frame((rng.random((224, 224, 3)) * 255).astype(np.uint8), "jpeg", 90) for _ in range(n)]


def start_server(env_extra: dict[str, str], core: int) -> tuple[subprocess.Popen, str]:
    port = free_port()
    env = {**os.environ, "DETECTOR_THREADS": "1", "OMP_NUM_THREADS": "1", "DETECTOR_PORT": str(port), **env_extra}
    cmd = [
        sys.executable,
        "-m",
        "uvicorn",
        "--factory",
        "services.detector.main:app_factory",
        "--host",
        "127.0.0.1",
        "--port",
        str(port),
        "--log-level",
        "warning",
    ]
    if hasattr(os, "sched_setaffinity") and shutil_which("taskset"):
        cmd = ["taskset", "-c", str(core), *cmd]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env)
    url = f"http://127.0.0.1:{port}"
    deadline = time.time() + 120
    while time.time() < deadline:
        try:
            if httpx.get(f"{url}/readyz", timeout=1).status_code == 200:
                return proc, url
        except httpx.HTTPError:
            pass
        if proc.poll() is not None:
            raise RuntimeError(f"the detector exited with {proc.returncode}")
        time.sleep(0.2)
    proc.kill()
    raise RuntimeError("the detector did not become ready in 120 s")


def shutil_which(name: str) -> str | None:
    import shutil

    return shutil.which(name)


def measure(url: str, frames: list[bytes], n_constraints: int, requests: int, warmup: int, scene: str) -> dict:
    body = {"request": json.dumps({"constraints": CONSTRAINTS[scene][:n_constraints], "scene": scene})}
    client_ms, server_ms = [], []
    with httpx.Client(base_url=url, timeout=30) as client:
        for i in range(warmup + requests):
            frame = frames[i % len(frames)]
            t0 = time.perf_counter()
            r = client.post("/v1/detect", files={"frame": ("f.jpg", frame, "image/jpeg")}, data=body)
            elapsed = (time.perf_counter() - t0) * 1000
            r.raise_for_status()
            if i >= warmup:
                client_ms.append(elapsed)
                server_ms.append(r.json()["latency_ms"])
    return {
        "constraints": n_constraints,
        "requests": requests,
        "http": percentiles(client_ms),
        "server": percentiles(server_ms),
    }


def percentiles(xs: list[float]) -> dict:
    q = np.percentile(xs, [50, 90, 99])
    return {
        "p50_ms": round(float(q[0]), 2),
        "p90_ms": round(float(q[1]), 2),
        "p99_ms": round(float(q[2]), 2),
        "mean_ms": round(statistics.fmean(xs), 2),
        "max_ms": round(max(xs), 2),
    }


def backend_env(name: str, tmp: Path, model: str | None = None) -> dict[str, str]:
    if name == "compact":
        return {"DETECTOR_BACKEND": "compact", **({"DETECTOR_MODEL": model} if model else {})}
    if name == "blip2-tiny":
        from tests.detector.tiny_vlm import save_tiny_blip2

        return {"DETECTOR_BACKEND": "blip2", "DETECTOR_MODEL": str(save_tiny_blip2(tmp / "blip2-tiny", "t5"))}
    raise SystemExit(f"unknown backend {name!r}; choose compact or blip2-tiny")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=300)
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--backends", default="compact,blip2-tiny")
    parser.add_argument("--core", type=int, default=0, help="CPU core the server is pinned to")
    parser.add_argument("--model", default=None, help="compact weights folder (default: the committed ones)")
    parser.add_argument("--scene", choices=sorted(CONSTRAINTS), default="tabletop")
    parser.add_argument("--frames", type=Path, default=None, help="default: the scene's committed test frames")
    args = parser.parse_args()
    frames = sample_frames(
        64, args.frames or ROOT / "services" / "detector" / "splits" / args.scene / "frames" / "test"
    )
    results = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.backends.split(","):
            proc, url = start_server(backend_env(name, Path(tmp), args.model), args.core)
            try:
                for n in (1, 4):
                    row = {"backend": name, **measure(url, frames, n, args.requests, args.warmup, args.scene)}
                    results.append(row)
                    print(
                        f"{name:<11} {n} constraint(s): HTTP p50 {row['http']['p50_ms']:.2f} ms  "
                        f"p99 {row['http']['p99_ms']:.2f} ms"
                        f"  | server p50 {row['server']['p50_ms']:.2f} ms  p99 {row['server']['p99_ms']:.2f} ms"
                    )
            finally:
                proc.terminate()
                proc.wait(timeout=30)
    print(
        json.dumps(
            {
                "date": time.strftime("%Y-%m-%d"),
                "machine": f"{os.cpu_count()}-core CPU, {platform.machine()}",
                "server": f"pinned to core {args.core}, 1 thread",
                "scene": args.scene,
                "results": results,
            },
            indent=2,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
