"""Admission control on the real stack: N realtime stacking episodes submitted at once to
`doremi up`'s four service processes (symbolic planner, compact detector, MuJoCo sim, orchestrator
on loopback), with the orchestrator admitting realtime episodes by the detector's measured
throughput, with admission off (a capacity of N: everything starts at once, as before), or with a
configured ``ORCH_REALTIME_CAPACITY``.

Per run: how many ran at once at most (from the tasks' start and end times), each task's status,
missed-tick share and reason, and the wall time of the whole batch.

    .venv/bin/python benchmarks/admission.py [--episodes 8] [--drop-p 0.1] [--capacities measured,off,3]
"""

import argparse
import json
import os
import sys
import tempfile
import time
from datetime import datetime
from pathlib import Path

import httpx

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def run(episodes: int, drop_p: float, capacity: int | None, log_dir: Path) -> dict:
    from doremi.launcher import ServiceGroup

    orchestrator = {"ORCH_DB_PATH": str(log_dir / "orch.sqlite3"), "ORCH_MAX_CONCURRENT_EPISODES": str(episodes)}
    if capacity is not None:
        orchestrator["ORCH_REALTIME_CAPACITY"] = str(capacity)
    extra = {"orchestrator": orchestrator}
    started = time.perf_counter()
    with ServiceGroup(
        ["planner", "detector", "sim", "orchestrator"], log_dir=log_dir, ready_timeout_s=180, extra_env=extra
    ) as group:
        frames_per_s = httpx.get(f"{group.urls['detector']}/readyz").json().get("frames_per_s")
        with httpx.Client(base_url=group.urls["orchestrator"], timeout=30) as client:
            ids = []
            for seed in range(episodes):
                body = {
                    "task": "stack_in_order",
                    "instruction": "Stack blocks in the order of blue, red, and green",
                    "seed": seed,
                    "clock": "realtime",
                    "policy": "doremi",
                    "disturbances": {"drop_p": drop_p},
                }
                ids.append(client.post("/v1/tasks", json=body).json()["id"])
            submitted = time.perf_counter()
            records = {}
            while len(records) < len(ids):
                for task_id in ids:
                    if task_id not in records:
                        record = client.get(f"/v1/tasks/{task_id}").json()
                        if record["status"] not in ("queued", "running"):
                            records[task_id] = record
                time.sleep(0.5)
            wall = time.perf_counter() - submitted
    spans = [
        (datetime.fromisoformat(r["started_at"]), datetime.fromisoformat(r["ended_at"]))
        for r in records.values()
        if r.get("started_at")
    ]
    at_once = max(sum(1 for s, e in spans if s <= start < e) for start, _ in spans) if spans else 0
    tasks = []
    for task_id in ids:
        r = records[task_id]
        result = r.get("result") or {}
        ticks = result.get("detector_ticks", 0) + result.get("missed_ticks", 0)
        tasks.append(
            {
                "seed": r["request"]["seed"],
                "status": r["status"],
                "missed_share": round(result.get("missed_ticks", 0) / ticks, 3) if ticks else None,
                "reason": (r.get("error") or result.get("ended_reason") or "")[:90],
            }
        )
    return {
        "admission": "measured" if capacity is None else f"capacity {capacity}",
        "detector_frames_per_s": frames_per_s,
        "max_at_once": at_once,
        "succeeded": sum(t["status"] == "succeeded" for t in tasks),
        "monitored_blind": sum("monitored blind" in t["reason"] for t in tasks),
        "missed_share_max": max((t["missed_share"] or 0) for t in tasks),
        "wall_s": round(wall, 1),
        "startup_s": round(submitted - started, 1),
        "tasks": tasks,
        "load_average_1m": round(os.getloadavg()[0], 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--drop-p", type=float, default=0.1)
    parser.add_argument(
        "--capacities",
        default="measured,off",
        help="'measured', 'off' (a capacity of --episodes) or a number, each run",
    )
    args = parser.parse_args()
    for name in args.capacities.split(","):
        capacity = None if name == "measured" else args.episodes if name == "off" else int(name)
        with tempfile.TemporaryDirectory(prefix="admission-") as tmp:
            print(json.dumps(run(args.episodes, args.drop_p, capacity, Path(tmp))), flush=True)


if __name__ == "__main__":
    main()
