"""The orchestrator killed with SIGKILL again and again mid-episode, on real planner and sim processes
(loopback): no task is lost, every queued task runs after the restart, the sim sessions of the
interrupted episodes are closed by the restarted orchestrator (not by the sim's lease, 60 s by
default), and the SQLite database stays intact. A graceful stop (SIGTERM) keeps queued tasks queued."""

import json
import os
import signal
import sqlite3
import time
from pathlib import Path

import httpx
import pytest

from doremi.launcher import ServiceGroup

TASK = {
    "task": "stack_in_order",
    "instruction": "Stack blocks in the order of blue, red, and green",
    "detector": "oracle",
    "clock": "realtime",
    "time_limit_s": 4.0,
}
FINAL = {"succeeded", "failed", "interrupted"}


@pytest.fixture(scope="module")
def backends(tmp_path_factory):
    with ServiceGroup(["planner", "sim"], log_dir=tmp_path_factory.mktemp("logs"), ready_timeout_s=120) as group:
        yield group


def start_orchestrator(backends: ServiceGroup, db: Path, port: int | None = None) -> ServiceGroup:
    env = {"ORCH_DB_PATH": str(db), "ORCH_MAX_CONCURRENT_EPISODES": "2"}
    return ServiceGroup(
        ["orchestrator"],
        ports={"orchestrator": port} if port else None,
        log_dir=db.parent / "logs",
        ready_timeout_s=120,
        extra_env={"orchestrator": env},
        peer_ports=backends.ports,
    ).start()


def stored(db: Path, sql: str, *params) -> list[tuple]:
    with sqlite3.connect(db) as conn:
        return conn.execute(sql, params).fetchall()


def opened_sessions(db: Path, task_id: str) -> list[str]:
    rows = stored(db, "SELECT data FROM events WHERE task_id = ? AND kind = 'session_opened'", task_id)
    return [json.loads(data)["session_id"] for (data,) in rows]


def statuses(db: Path) -> dict[str, str]:
    return dict(stored(db, "SELECT id, status FROM tasks"))


def submit(base: str, n: int) -> list[str]:
    ids = []
    for _ in range(n):
        response = httpx.post(f"{base}/v1/tasks", json=TASK, timeout=10)
        assert response.status_code == 202, response.text
        ids.append(response.json()["id"])
    return ids


def wait_for(condition, what: str, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def sim_sessions(backends: ServiceGroup) -> list[str]:
    return httpx.get(f"{backends.urls['sim']}/v1/sessions", timeout=10).json()["sessions"]


def kill(group: ServiceGroup) -> None:
    os.killpg(group.running[0].pid, signal.SIGKILL)  # no shutdown handler runs
    group.running[0].process.wait(10)
    group.running = []


@pytest.mark.parametrize("kills", [2, pytest.param(10, marks=pytest.mark.slow)])
def test_sigkill_mid_episode_loses_no_task_and_leaves_no_session(backends, tmp_path, kills):
    db = tmp_path / "orchestrator.sqlite3"
    orchestrator = start_orchestrator(backends, db)
    port, base = orchestrator.ports["orchestrator"], orchestrator.urls["orchestrator"]
    submitted = submit(base, 4)
    ran_to_the_end: set[str] = set()  # queued at a kill, so they must run after it
    try:
        for _ in range(kills):

            def two_mid_episode() -> bool:
                running = [t for t, s in statuses(db).items() if s == "running"]
                return len(running) == 2 and all(opened_sessions(db, t) for t in running)

            wait_for(two_mid_episode, "two episodes with open sim sessions")
            at_kill = statuses(db)
            kill(orchestrator)
            left_open = {s for t, st in at_kill.items() if st == "running" for s in opened_sessions(db, t)}
            left_open &= set(sim_sessions(backends))
            assert left_open  # the crash left sessions open ...
            ran_to_the_end |= {t for t, st in at_kill.items() if st == "queued"}
            orchestrator = start_orchestrator(backends, db, port)
            assert not set(left_open) & set(sim_sessions(backends))  # ... the restart closed them
            for task_id, status in at_kill.items():
                if status == "running":
                    assert statuses(db)[task_id] == "interrupted"
            submitted += submit(base, 2)

        wait_for(lambda: set(statuses(db).values()) <= FINAL, "every task to end", timeout_s=180)
        final = statuses(db)
        assert set(final) == set(submitted)  # no task lost
        for task_id in submitted:
            kinds = [k for (k,) in stored(db, "SELECT kind FROM events WHERE task_id = ? ORDER BY seq", task_id)]
            assert "task_started" in kinds and kinds[0] == "task_queued", (task_id, kinds)
        never_killed_running = ran_to_the_end - {t for t, s in final.items() if s == "interrupted"}
        for task_id in never_killed_running | (set(submitted[-2:])):
            assert final[task_id] in ("succeeded", "failed"), (task_id, final[task_id])
            assert stored(db, "SELECT result FROM tasks WHERE id = ?", task_id)[0][0] is not None
        assert sim_sessions(backends) == []
        assert stored(db, "PRAGMA integrity_check") == [("ok",)]
    finally:
        orchestrator.stop()


def test_a_graceful_stop_keeps_queued_tasks_queued_and_they_run_after_the_restart(backends, tmp_path):
    db = tmp_path / "orchestrator.sqlite3"
    orchestrator = start_orchestrator(backends, db)
    port, base = orchestrator.ports["orchestrator"], orchestrator.urls["orchestrator"]
    try:
        submitted = submit(base, 4)
        wait_for(lambda: list(statuses(db).values()).count("running") == 2, "two running episodes")
        queued = [t for t, s in statuses(db).items() if s == "queued"]
        assert len(queued) == 2
        orchestrator.stop()  # SIGTERM, as `doremi down` sends
        after_stop = statuses(db)
        assert all(after_stop[t] == "queued" for t in queued), after_stop
        orchestrator = start_orchestrator(backends, db, port)
        wait_for(lambda: set(statuses(db).values()) <= FINAL, "every task to end")
        final = statuses(db)
        assert set(final) == set(submitted)
        assert all(final[t] in ("succeeded", "failed") for t in queued), final
        for task_id in queued:
            kinds = [k for (k,) in stored(db, "SELECT kind FROM events WHERE task_id = ? ORDER BY seq", task_id)]
            assert kinds.count("task_queued") == 1 and kinds.count("task_ended") == 1, kinds
            assert "task_interrupted" not in kinds
        assert sim_sessions(backends) == []
    finally:
        orchestrator.stop()
