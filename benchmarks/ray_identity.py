"""`doremi eval` through Ray against the local pool: the same suite and seeds both ways, the
per-episode results compared field by field (wall-clock times aside), and each run's wall time.

Without ``--ray-address`` a Ray head is started on 127.0.0.1 (``--num-cpus``, no dashboard) in its
own process group and stopped by its id afterwards.

    .venv/bin/python benchmarks/ray_identity.py [--suite table8 --seeds 1 --episodes 2 --max-levels 1]
                                                [--workers 2] [--ray-address ADDR] [--num-cpus 2]
"""

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

WALL_CLOCK = {"wall_time_s", "abort_latencies_s", "abort_latency_s"}


def without_wall_clock(value):
    if isinstance(value, dict):
        return {k: without_wall_clock(v) for k, v in value.items() if k not in WALL_CLOCK}
    if isinstance(value, list):
        return [without_wall_clock(v) for v in value]
    return value


def local_head(num_cpus: int, temp: Path) -> tuple[subprocess.Popen, str]:
    from doremi.launcher import free_port

    ray_bin = str(Path(sys.executable).with_name("ray"))
    port = free_port()
    env = {**os.environ, "PYTHONPATH": str(ROOT), "RAY_USAGE_STATS_ENABLED": "0"}
    head = subprocess.Popen(
        [ray_bin, "start", "--head", "--block", "--node-ip-address=127.0.0.1", f"--port={port}"]
        + [f"--num-cpus={num_cpus}", "--include-dashboard=false", f"--temp-dir={temp}"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=(temp / "head.log").open("wb"),
        start_new_session=True,
    )
    address = f"127.0.0.1:{port}"
    while subprocess.run([ray_bin, "status", f"--address={address}"], env=env, capture_output=True).returncode:
        if head.poll() is not None:
            raise RuntimeError((temp / "head.log").read_text()[-2000:])
        time.sleep(1)
    return head, address


def stop_head(head: subprocess.Popen) -> None:
    """SIGTERM to the head's process group (``ray start --block`` then stops its processes), SIGKILL after 60 s."""
    os.killpg(head.pid, signal.SIGTERM)
    try:
        head.wait(60)
    except subprocess.TimeoutExpired:
        os.killpg(head.pid, signal.SIGKILL)
        head.wait(10)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="table8")
    parser.add_argument("--seeds", default="1")
    parser.add_argument("--episodes", default="2")
    parser.add_argument("--max-levels", default="1")
    parser.add_argument("--workers", default="2")
    parser.add_argument("--ray-address")
    parser.add_argument("--num-cpus", type=int, default=2)
    args = parser.parse_args()
    from doremi.cli import main as doremi
    from evaluation.report import load_results, records_of

    common = ["eval", "--suite", args.suite, "--seeds", args.seeds, "--episodes", args.episodes]
    common += ["--max-levels", args.max_levels, "--planner-backend", "symbolic", "--detector-mode", "oracle"]
    out = Path(tempfile.mkdtemp(prefix="ray-identity-"))
    head = None
    address = args.ray_address
    if address is None:
        head, address = local_head(args.num_cpus, out)
    try:
        walls = {}
        for name, extra in (("pool", ["--workers", args.workers]), ("ray", ["--ray-address", address])):
            started = time.perf_counter()
            assert doremi([*common, "--out", str(out / name), *extra]) == 0
            walls[name] = round(time.perf_counter() - started, 1)
    finally:
        if head is not None:
            stop_head(head)
    pool, on_ray = (records_of(load_results(out / name)) for name in ("pool", "ray"))
    same = sum(
        without_wall_clock(a.result) == without_wall_clock(b.result) and a.task == b.task for a, b in zip(pool, on_ray)
    )
    print(
        json.dumps(
            {
                "episodes": len(pool),
                "identical": same,
                "ray_episodes": len(on_ray),
                "wall_s": walls,
                "successes": {"pool": sum(r.success for r in pool), "ray": sum(r.success for r in on_ray)},
                "violations": {
                    name: sum(len(r.result["violations"]) for r in rs) for name, rs in (("pool", pool), ("ray", on_ray))
                },
                "load_average_1m": round(os.getloadavg()[0], 2),
            }
        )
    )


if __name__ == "__main__":
    main()
