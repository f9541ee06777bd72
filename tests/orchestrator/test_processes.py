"""The orchestrator's REST API end to end on real service processes (uvicorn on loopback, started
by the project's launcher): planner, sim and orchestrator, the ground-truth detector."""

import time

import httpx
import pytest

from doremi.launcher import ServiceGroup


@pytest.mark.slow
def test_rest_episode_on_real_processes(tmp_path):
    extra = {"orchestrator": {"ORCH_DB_PATH": str(tmp_path / "orch.sqlite3")}}
    with ServiceGroup(
        ["planner", "sim", "orchestrator"], log_dir=tmp_path / "logs", ready_timeout_s=120, extra_env=extra
    ) as group:
        base = group.urls["orchestrator"]
        body = {
            "task": "stack_in_order",
            "instruction": "Stack blocks in the order of blue, red, and green",
            "seed": 4,
            "disturbances": {"drop_p": 0.5},
            "detector": "oracle",
            "policy": "doremi",
            "clock": "fast",
        }
        with httpx.Client(base_url=base, timeout=30) as client:
            accepted = client.post("/v1/tasks", json=body)
            assert accepted.status_code == 202
            task_id = accepted.json()["id"]
            deadline = time.monotonic() + 120
            while (record := client.get(f"/v1/tasks/{task_id}").json())["status"] in ("queued", "running"):
                assert time.monotonic() < deadline
                time.sleep(0.1)
            assert record["status"] == "succeeded", record["error"]
            result = record["result"]
            assert result["violations"] and len(result["detection_times_s"]) == len(result["violations"])
            assert result["n_plans"] == len(result["steps"])
            stream = client.get(f"/v1/tasks/{task_id}/events").text
            kinds = [line.split(": ", 1)[1] for line in stream.splitlines() if line.startswith("event: ")]
            assert kinds[0] == "task_queued" and kinds[-1] == "task_ended"
            assert kinds.count("violation") == len(result["violations"])
            assert client.get("/readyz").json()["backend"] == "sqlite"
