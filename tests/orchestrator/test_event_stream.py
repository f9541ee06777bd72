"""The event stream's edges on a real orchestrator process (loopback, fake services): offsets beyond
an SQLite integer are a 4xx problem naming the field, and a client that disconnects mid-stream
closes its stream cleanly (nothing logged)."""

import asyncio
import os
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

from orchestrator.events import TaskChannel
from tests.orchestrator.test_restart import free_port

ROOT = Path(__file__).resolve().parents[2]
TOO_BIG = str(2**63)  # one more than SQLite's largest integer


@pytest.fixture
def orchestrator(tmp_path):
    port, log = free_port(), tmp_path / "orchestrator.log"
    with open(log, "wb") as out:
        process = subprocess.Popen(
            [sys.executable, "-m", "tests.orchestrator.serve_with_fakes", str(port), str(tmp_path / "o.sqlite3")],
            cwd=ROOT,
            env={**os.environ, "PYTHONPATH": str(ROOT)},
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60
        while True:
            try:
                if httpx.get(f"{base}/readyz", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert process.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.1)
        yield base, log
    finally:
        process.terminate()
        process.wait(20)


def submit(base: str, clock: str) -> str:
    body = {
        "task": "stack_in_order",
        "instruction": "Stack blocks in the order of blue, red, and green",
        "clock": clock,
    }
    return httpx.post(f"{base}/v1/tasks", json=body, timeout=5).json()["id"]


def test_offsets_beyond_an_sqlite_integer_are_a_problem_naming_the_field(orchestrator):
    base, _ = orchestrator
    task_id = submit(base, "fast")
    after = httpx.get(f"{base}/v1/tasks/{task_id}/events", params={"after": TOO_BIG}, timeout=10)
    assert after.status_code == 422 and after.headers["content-type"] == "application/problem+json"
    assert [e["field"] for e in after.json()["errors"]] == ["query.after"]
    header = httpx.get(f"{base}/v1/tasks/{task_id}/events", headers={"Last-Event-ID": TOO_BIG}, timeout=10)
    assert header.status_code == 400 and header.headers["content-type"] == "application/problem+json"
    assert [e["field"] for e in header.json()["errors"]] == ["Last-Event-ID"]
    largest = httpx.get(f"{base}/v1/tasks/{task_id}/events", params={"after": str(2**63 - 1)}, timeout=30)
    assert largest.status_code == 200 and "event:" not in largest.text  # nothing comes after the largest seq


def test_a_client_leaving_a_live_stream_closes_it_cleanly(orchestrator):
    base, log = orchestrator
    task_id = submit(base, "realtime")
    for _ in range(3):  # leave mid-stream, several times, while the episode emits events
        with httpx.stream("GET", f"{base}/v1/tasks/{task_id}/events", timeout=10) as stream:
            lines = stream.iter_lines()
            assert next(line for line in lines if line.startswith("event: "))
    deadline = time.monotonic() + 60
    while httpx.get(f"{base}/v1/tasks/{task_id}", timeout=5).json()["status"] in ("queued", "running"):
        assert time.monotonic() < deadline
        time.sleep(0.1)
    # a live stream seen to its end after the others left: the task's channel still serves followers
    kinds = [line for line in httpx.get(f"{base}/v1/tasks/{task_id}/events", timeout=10).text.splitlines()]
    assert "event: task_ended" in kinds
    text = log.read_text()
    assert "Traceback" not in text and "already running" not in text, text


async def test_a_live_follower_gets_only_events_after_its_offset():
    """A client resuming from an id beyond the newest event waits; live events at or below it never come."""

    class NullWriter:
        def put(self, event) -> None:
            pass

    channel = TaskChannel("t", NullWriter())
    channel.emit("task_queued", None)
    received: list[int] = []

    async def follow(after: int) -> None:
        async for event in channel.follow(after):
            received.append(event.seq)

    follower = asyncio.create_task(follow(2))
    await asyncio.sleep(0)  # subscribed
    for kind in ("task_started", "episode_started", "step_started", "step_ended"):
        channel.emit(kind, None)
    channel.close()
    await follower
    assert received == [3, 4]
