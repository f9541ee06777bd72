"""The REST API over fake services: submission, listing, SSE, cancellation, the queue."""

import asyncio
import json

import pytest

from orchestrator.main import create_app
from services.common.testing import running_app
from tests.orchestrator.fakes import FakeSim

STACK = {"task": "stack_in_order", "instruction": "Stack blocks in the order of blue, red, and green", "seed": 1}


@pytest.fixture
def make_app(fake_stack, settings):
    def make(sim: FakeSim | None = None, **overrides):
        stack = fake_stack(sim=sim)
        app = create_app(settings.model_copy(update=overrides), services=lambda request: stack.services())
        return app, stack

    return make


async def wait_status(client, task_id, statuses, timeout_s=20.0):
    async with asyncio.timeout(timeout_s):
        while True:
            record = (await client.get(f"/v1/tasks/{task_id}")).json()
            if record["status"] in statuses:
                return record
            await asyncio.sleep(0.02)


def parse_sse(text: str) -> list[dict]:
    events = []
    for block in text.strip().split("\n\n"):
        lines = dict(line.split(": ", 1) for line in block.splitlines() if ": " in line)
        events.append({"id": int(lines["id"]), "event": lines["event"], "data": json.loads(lines["data"])})
    return events


async def test_submit_runs_the_episode_and_stores_it_first(make_app):
    app, _ = make_app(sim=FakeSim(drop_at_s=[1.1]))
    async with running_app(app) as client:
        response = await client.post("/v1/tasks", json={**STACK, "disturbances": {"drop_p": 0.0}})
        assert response.status_code == 202
        body = response.json()
        assert response.headers["location"] == f"/v1/tasks/{body['id']}"
        assert await app.state.store.get_task(body["id"]) is not None  # stored before the 202
        record = await wait_status(client, body["id"], {"succeeded", "failed"})
        assert record["status"] == "succeeded"
        result = record["result"]
        assert result["success"] and len(result["violations"]) == 1
        stored = await app.state.store.get_task(body["id"])
        assert stored.status == "succeeded" and stored.result.n_plans == result["n_plans"]
        listed = (await client.get("/v1/tasks")).json()["tasks"]
        assert [t["id"] for t in listed] == [body["id"]]
        metrics = (await client.get("/metrics")).text
        assert 'doremi_episodes_total{policy="doremi",service="orchestrator",status="succeeded"} 1.0' in metrics
        assert 'doremi_violations_total{policy="doremi",service="orchestrator"} 1.0' in metrics
        assert 'doremi_abort_latency_seconds_count{service="orchestrator"} 1.0' in metrics


async def test_bad_input_is_a_problem_naming_the_field(make_app):
    app, _ = make_app()
    async with running_app(app) as client:
        response = await client.post("/v1/tasks", json={**STACK, "ensemble_k": 0, "policy": "nope"})
        assert response.status_code == 422
        assert response.headers["content-type"].startswith("application/problem+json")
        fields = {e["field"] for e in response.json()["errors"]}
        assert {"body.ensemble_k", "body.policy"} <= fields
        response = await client.post("/v1/tasks", json={**STACK, "scene": "room"})
        assert response.status_code == 422 and "belongs to scene" in response.json()["detail"]
        missing = await client.get("/v1/tasks/nope")
        assert missing.status_code == 404 and missing.json()["title"] == "Task not found"


async def test_events_replay_from_the_start_and_after_a_seq(make_app):
    app, _ = make_app(sim=FakeSim(drop_at_s=[1.1]))
    async with running_app(app) as client:
        task_id = (await client.post("/v1/tasks", json=STACK)).json()["id"]
        live = await client.get(f"/v1/tasks/{task_id}/events")  # follows the live episode to its end
        assert live.headers["content-type"].startswith("text/event-stream")
        events = parse_sse(live.text)
        assert [e["id"] for e in events] == list(range(len(events)))
        assert events[0]["event"] == "task_queued" and events[-1]["event"] == "task_ended"
        kinds = [e["event"] for e in events]
        assert {"plan", "step_started", "detector_tick", "violation", "skill_aborted", "episode_ended"} <= set(kinds)
        replay = parse_sse((await client.get(f"/v1/tasks/{task_id}/events")).text)
        assert replay == events
        tail = parse_sse((await client.get(f"/v1/tasks/{task_id}/events", headers={"Last-Event-ID": "5"})).text)
        assert tail == events[6:]
        bad = await client.get(f"/v1/tasks/{task_id}/events", headers={"Last-Event-ID": "x"})
        assert bad.status_code == 400 and bad.json()["errors"][0]["field"] == "Last-Event-ID"


async def test_delete_cancels_mid_episode(make_app):
    app, stack = make_app()
    async with running_app(app) as client:
        task_id = (await client.post("/v1/tasks", json={**STACK, "clock": "realtime"})).json()["id"]
        await wait_status(client, task_id, {"running"})
        await asyncio.sleep(0.4)
        response = await client.delete(f"/v1/tasks/{task_id}")
        assert response.status_code == 200
        record = response.json()
        assert record["status"] == "cancelled" and record["error"] == "cancelled by request"
        assert record["result"]["ended_reason"] == "cancelled"
        assert record["result"]["steps"][-1]["outcome"] == "cancelled"
        assert stack.sim.calls[-1] == "abort"  # the running skill was aborted on the sim...
        assert len(stack.sim.closed) == 1  # ...and its session closed
        again = await client.delete(f"/v1/tasks/{task_id}")
        assert again.status_code == 409 and again.json()["extensions"]["status"] == "cancelled"
        stored = await app.state.store.get_task(task_id)
        assert stored.status == "cancelled"
        events = parse_sse((await client.get(f"/v1/tasks/{task_id}/events")).text)
        assert [e["event"] for e in events][-2:] == ["task_cancelled", "task_ended"]


async def test_concurrency_is_bounded_and_the_rest_waits_queued(make_app):
    app, _ = make_app(max_concurrent_episodes=1)
    async with running_app(app) as client:
        first = (await client.post("/v1/tasks", json={**STACK, "clock": "realtime"})).json()["id"]
        second = (await client.post("/v1/tasks", json={**STACK, "seed": 2})).json()["id"]
        await wait_status(client, first, {"running"})
        assert (await client.get(f"/v1/tasks/{second}")).json()["status"] == "queued"
        queued = (await client.get("/v1/tasks", params={"status": "queued"})).json()["tasks"]
        assert [t["id"] for t in queued] == [second]
        await client.delete(f"/v1/tasks/{first}")
        assert (await wait_status(client, second, {"succeeded", "failed"}))["status"] == "succeeded"


async def test_a_quiet_live_stream_sends_keepalive_comments(make_app, monkeypatch):
    import orchestrator.api

    monkeypatch.setattr(orchestrator.api, "KEEPALIVE_S", 0.05)
    app, stack = make_app()
    stack.planner.delay_s = 0.3  # the episode is quiet while the planner thinks
    async with running_app(app) as client:
        task_id = (
            await client.post(
                "/v1/tasks",
                json={**STACK, "task": "pick_place", "instruction": "Pick the red block and place it in the fixture"},
            )
        ).json()["id"]
        text = (await client.get(f"/v1/tasks/{task_id}/events")).text
        assert ": keep-alive" in text
        blocks = [b for b in text.strip().split("\n\n") if not b.startswith(":")]
        assert parse_sse("\n\n".join(blocks))[-1]["event"] == "task_ended"


@pytest.mark.slow
async def test_answers_link_the_video_and_a_generated_instruction_is_kept(tmp_path):
    from orchestrator.config import OrchestratorSettings
    from orchestrator.stack import needed_services, open_stack

    settings = OrchestratorSettings(db_path=str(tmp_path / "tasks.sqlite3"), video_dir=str(tmp_path / "videos"))
    filmed_task = {"task": "stack_in_order", "seed": 3, "detector": "oracle", "record_video": True}
    async with open_stack(settings, include=needed_services("oracle")) as services:
        app = create_app(settings, services=lambda request: services)
        async with running_app(app) as client:
            filmed = (await client.post("/v1/tasks", json=filmed_task)).json()
            plain = (await client.post("/v1/tasks", json={**STACK, "detector": "oracle"})).json()
            task = f"/v1/tasks/{filmed['id']}"
            assert filmed["links"] == {"self": task, "events": f"{task}/events", "video": f"{task}/video"}
            assert set(plain["links"]) == {"self", "events"}, "no video link for a task that is not filmed"
            record = await wait_status(client, filmed["id"], {"succeeded", "failed"}, timeout_s=120)
            await wait_status(client, plain["id"], {"succeeded", "failed"}, timeout_s=120)
            events = parse_sse((await client.get(filmed["links"]["events"])).text)
            [opened] = [e["data"]["data"] for e in events if e["event"] == "session_opened"]
            assert opened["instruction"] and record["request"]["instruction"] == opened["instruction"]
            stored = await app.state.store.get_task(filmed["id"])
            assert stored.request.instruction == opened["instruction"], "the stored task keeps it too"
            [written] = [e["data"]["data"] for e in events if e["event"] == "video_written"]
            assert written == {"url": filmed["links"]["video"]}
            video = await client.get(written["url"])
    assert video.status_code == 200 and video.headers["content-type"] == "video/mp4"
