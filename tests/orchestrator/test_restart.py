"""The orchestrator killed mid-episode lists the task as interrupted, with its events, after it starts again."""

import os
import signal
import socket
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import httpx
import pytest

ROOT = Path(__file__).resolve().parents[2]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def start(port: int, db: Path) -> subprocess.Popen:
    process = subprocess.Popen(
        [sys.executable, "-m", "tests.orchestrator.serve_with_fakes", str(port), str(db)],
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"http://127.0.0.1:{port}/readyz", timeout=1).status_code == 200:
                return process
        except httpx.HTTPError:
            pass
        if process.poll() is not None:
            raise RuntimeError(f"orchestrator exited with {process.returncode}")
        time.sleep(0.1)
    process.kill()
    raise RuntimeError("orchestrator did not become ready")


def stored_events(db: Path, task_id: str) -> list[str]:
    with sqlite3.connect(db) as conn:
        return [r[0] for r in conn.execute("SELECT kind FROM events WHERE task_id = ? ORDER BY seq", (task_id,))]


@pytest.mark.slow
def test_killed_mid_episode_is_interrupted_with_its_events(tmp_path):
    db = tmp_path / "orchestrator.sqlite3"
    port = free_port()
    process = start(port, db)
    try:
        body = {
            "task": "stack_in_order",
            "instruction": "Stack blocks in the order of blue, red, and green",
            "clock": "realtime",
        }
        task_id = httpx.post(f"http://127.0.0.1:{port}/v1/tasks", json=body, timeout=5).json()["id"]
        deadline = time.monotonic() + 30
        while "step_ended" not in stored_events(db, task_id):
            assert time.monotonic() < deadline, "the episode did not get through a step"
            time.sleep(0.05)
        os.killpg(process.pid, signal.SIGKILL)  # no shutdown handler runs
        process.wait(10)
        before = stored_events(db, task_id)
        assert "task_ended" not in before

        process = start(port, db)
        record = httpx.get(f"http://127.0.0.1:{port}/v1/tasks/{task_id}", timeout=5).json()
        assert record["status"] == "interrupted"
        assert "stopped while the episode ran" in record["error"]
        listed = httpx.get(f"http://127.0.0.1:{port}/v1/tasks", params={"status": "interrupted"}, timeout=5).json()[
            "tasks"
        ]
        assert [t["id"] for t in listed] == [task_id]
        stream = httpx.get(f"http://127.0.0.1:{port}/v1/tasks/{task_id}/events", timeout=10).text
        kinds = [line.split(": ", 1)[1] for line in stream.splitlines() if line.startswith("event: ")]
        assert kinds[: len(before)] == before  # every event written before the kill is still there
        assert kinds[len(before) :] == ["task_interrupted"]
        assert {"task_queued", "task_started", "plan", "step_started", "step_ended"} <= set(kinds)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGTERM)
            process.wait(10)
