"""The task API under read load while episodes run: ``--requests`` GETs, ``--concurrency`` at a time,
against a real orchestrator (its own process on loopback, beside real planner, detector and sim
processes, ``doremi up``'s launcher) while ``--episodes`` realtime DoReMi stacking episodes with
drops run on it. The GETs are what watchers and clients ask: the task list, each task's record, the
a frame the detector judged in each task, ``/healthz``. Reported: latency p50, p90, p99 and max,
errors (any transport error or non-2xx answer), the CPU the orchestrator process and this client
spent per request (the orchestrator's includes its episodes' work meanwhile), and whether the
episodes were still running at the end of the load.

    .venv/bin/python benchmarks/api_load.py [--requests 2000] [--concurrency 32] [--episodes 2] \\
        [--warmup-ticks 10] [--token T]

With ``--token`` the orchestrator asks for a bearer token (ORCH_TOKENS) and every GET sends it.
"""

import argparse
import asyncio
import json
import os
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(Path(__file__).resolve().parent), str(REPO)]
from orchestrator_realtime import percentile  # noqa: E402

from doremi.launcher import ServiceGroup  # noqa: E402

TASK = {
    "task": "stack_in_order",
    "instruction": "Stack blocks in the order of blue, red, and green",
    "policy": "doremi",
    "clock": "realtime",
    "disturbances": {"drop_p": 0.3},
    "time_limit_s": 120.0,
}


async def judged_frame(client: httpx.AsyncClient, task_id: str, ticks: int) -> int:
    """A frame the detector judged in the task, once it has judged ``ticks`` of them (the load starts on
    episodes in their stride, past the detector's first, slower forwards)."""
    seen = 0
    async with asyncio.timeout(120), client.stream("GET", f"/v1/tasks/{task_id}/events") as events:
        async for line in events.aiter_lines():
            if line.startswith("data:"):
                event = json.loads(line[5:])
                if event["kind"] == "detector_tick" and "frame" in event["data"]:
                    seen += 1
                    if seen >= ticks:
                        return event["data"]["frame"]
    raise RuntimeError(f"task {task_id} ended after {seen} detector ticks")


class Connection:
    """A keep-alive HTTP/1.1 connection that sends GETs and reads their answers, and no more: the
    load's client must cost far less than the server it measures (an httpx request costs about
    5 ms of CPU here, four times the orchestrator's side of it)."""

    def __init__(self, host: str, port: int, headers: dict[str, str]) -> None:
        self.host, self.port = host, port
        self.extra = "".join(f"{name}: {value}\r\n" for name, value in headers.items())
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def get(self, path: str) -> int:
        if self.writer is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        request = f"GET {path} HTTP/1.1\r\nHost: {self.host}:{self.port}\r\n{self.extra}\r\n"
        self.writer.write(request.encode())
        head = await self.reader.readuntil(b"\r\n\r\n")
        status = int(head.split(b" ", 2)[1])
        length = 0
        for line in head.split(b"\r\n")[1:]:
            name, _, value = line.partition(b":")
            if name.strip().lower() == b"content-length":
                length = int(value)
            elif name.strip().lower() == b"transfer-encoding":
                raise RuntimeError(f"{path}: a chunked answer (this client reads only sized ones)")
        await self.reader.readexactly(length)
        return status

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            await self.writer.wait_closed()


async def load(base: str, headers: dict, task_ids: list[str], n: int, concurrency: int, pid: int, ticks: int) -> dict:
    async with httpx.AsyncClient(base_url=base, headers=headers, timeout=30) as client:
        frames = {task_id: await judged_frame(client, task_id, ticks) for task_id in task_ids}
    paths = ["/v1/tasks", "/healthz"]
    for task_id in task_ids:
        paths += [f"/v1/tasks/{task_id}", f"/v1/tasks/{task_id}/frames/{frames[task_id]}"]
    url = httpx.URL(base)
    latencies: list[float] = []
    errors: dict[str, int] = {}
    counter = iter(range(n))

    async def worker() -> None:
        connection = Connection(url.host, url.port, headers)
        try:
            for i in counter:
                path = paths[i % len(paths)]
                start = time.perf_counter()
                try:
                    async with asyncio.timeout(30):
                        status = await connection.get(path)
                    failure = None if status < 300 else f"{path} {status}"
                except (OSError, asyncio.IncompleteReadError, TimeoutError) as exc:
                    failure = f"{path} {type(exc).__name__}"
                    await connection.close()
                    connection = Connection(url.host, url.port, headers)
                latencies.append((time.perf_counter() - start) * 1000)
                if failure:
                    errors[failure] = errors.get(failure, 0) + 1
        finally:
            await connection.close()

    cpu_before = process_cpu_s(pid)
    client_before = time.process_time()
    start = time.perf_counter()
    await asyncio.gather(*(worker() for _ in range(concurrency)))
    wall = time.perf_counter() - start
    return {
        "requests": len(latencies),
        "wall_s": round(wall, 2),
        "requests_per_s": round(len(latencies) / wall, 1),
        "p50_ms": round(percentile(latencies, 0.50), 1),
        "p90_ms": round(percentile(latencies, 0.90), 1),
        "p99_ms": round(percentile(latencies, 0.99), 1),
        "max_ms": round(max(latencies), 1),
        "errors": errors,
        "orchestrator_cpu_ms_per_request": round((process_cpu_s(pid) - cpu_before) * 1000 / n, 2),
        "client_cpu_ms_per_request": round((time.process_time() - client_before) * 1000 / n, 2),
        "paths": paths,
    }


ORCHESTRATOR_PID = [0]


def process_cpu_s(pid: int) -> float:
    """User + system CPU seconds of a process so far (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--requests", type=int, default=2000)
    parser.add_argument("--concurrency", type=int, default=32)
    parser.add_argument("--episodes", type=int, default=2)
    parser.add_argument("--warmup-ticks", type=int, default=10, help="detector ticks of each episode before the load")
    parser.add_argument("--token", default=None, help="run the orchestrator with this token (client 'bench')")
    args = parser.parse_args()

    state = Path(tempfile.mkdtemp(prefix="api-load-"))
    orchestrator_env = {
        "ORCH_DB_PATH": str(state / "tasks.sqlite3"),
        "ORCH_VIDEO_DIR": str(state / "videos"),
        "ORCH_MAX_CONCURRENT_EPISODES": str(args.episodes),
    }
    headers = {}
    if args.token:
        orchestrator_env["ORCH_TOKENS"] = f"bench:{args.token}"
        headers["Authorization"] = f"Bearer {args.token}"
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    names = ["planner", "detector", "sim", "orchestrator"]
    with ServiceGroup(
        names, log_dir=state / "logs", ready_timeout_s=300, extra_env={"orchestrator": orchestrator_env}
    ) as group:
        base = group.urls["orchestrator"]
        pid = next(s.pid for s in group.running if s.name == "orchestrator")
        ids = []
        for seed in range(args.episodes):
            accepted = httpx.post(f"{base}/v1/tasks", json={**TASK, "seed": 18 + seed}, headers=headers, timeout=30)
            accepted.raise_for_status()
            ids.append(accepted.json()["id"])

        def statuses() -> list[str]:
            return [httpx.get(f"{base}/v1/tasks/{i}", headers=headers, timeout=30).json()["status"] for i in ids]

        deadline = time.monotonic() + 120
        while statuses() != ["running"] * len(ids):
            assert time.monotonic() < deadline, f"the episodes did not start: {statuses()}"
            time.sleep(0.2)
        load_before = os.getloadavg()
        result = asyncio.run(load(base, headers, ids, args.requests, args.concurrency, pid, args.warmup_ticks))
        load_ended = datetime.now(UTC)
        records = [httpx.get(f"{base}/v1/tasks/{i}", headers=headers, timeout=30).json() for i in ids]
        after = [r["status"] for r in records]
        result |= {
            "episodes": len(ids),
            "episodes_running_at_the_end": after.count("running"),
            "episode_statuses_at_the_end": after,
            "episodes_ended_during_the_load_s_before_its_end": [
                round((load_ended - datetime.fromisoformat(r["ended_at"])).total_seconds(), 1)
                for r in records
                if r["ended_at"]
            ],
            "episode_end_reasons": [(r.get("result") or {}).get("ended_reason") or r.get("error") for r in records],
            "load_average_before": [round(x, 1) for x in load_before],
            "load_average_after": [round(x, 1) for x in os.getloadavg()],
            "token": bool(args.token),
        }
        for task_id in ids:
            httpx.delete(f"{base}/v1/tasks/{task_id}", headers=headers, timeout=30)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
