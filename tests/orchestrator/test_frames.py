"""The frames the detector judged: kept in a bounded ring per running episode, named by the
tick events, served by ``GET /v1/tasks/{id}/frames/{frame}`` live and, once stored, after the end."""

import json

from orchestrator.frames import FrameRing
from orchestrator.main import create_app
from services.common.testing import running_app
from tests.orchestrator.fakes import FakeSim
from tests.orchestrator.test_api import STACK, parse_sse, wait_status
from tests.orchestrator.test_policies import PICK_PLACE


def test_the_ring_keeps_the_last_frames_by_their_numbers():
    ring = FrameRing(3)
    numbers = [ring.put(f"jpeg {i}".encode(), "image/jpeg", i * 0.2) for i in range(5)]
    assert numbers == [0, 1, 2, 3, 4]
    assert ring.get(0) is None and ring.get(1) is None and ring.get(5) is None
    assert [ring.get(i).image for i in (2, 3, 4)] == [b"jpeg 2", b"jpeg 3", b"jpeg 4"]
    assert ring.get(4).sim_time_s == 0.8


async def test_tick_events_name_the_judged_frames_served_live_and_after_the_end(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    app = create_app(settings.model_copy(update={"frames_kept": 4}), services=lambda request: stack.services())
    async with running_app(app) as client:
        task_id = (await client.post("/v1/tasks", json=STACK)).json()["id"]
        await wait_status(client, task_id, {"succeeded", "failed"})
        events = parse_sse((await client.get(f"/v1/tasks/{task_id}/events")).text)
        judged = [e["data"]["data"] for e in events if e["event"] in ("detector_tick", "success_check")]
        ticks = [e["data"]["data"] for e in events if e["event"] == "detector_tick"]
        frames = [j["frame"] for j in judged]
        # every detector call judged a frame of its own: the monitor's ticks and DoReMi's effect checks
        assert len(frames) > 4 and frames == list(range(len(frames)))
        assert all("frame" in t and "violation_confidence" in t for t in ticks)

        for number in frames[-4:]:  # the last frames_kept, stored with the task when it ended
            response = await client.get(f"/v1/tasks/{task_id}/frames/{number}")
            assert response.status_code == 200 and response.headers["content-type"] == "image/jpeg"
            event = judged[number]
            frame = json.loads(response.content[4:])  # the fake sim's frame bytes, as it sent them
            assert frame["session"] and abs(float(response.headers["x-sim-time-s"]) - frame["t"]) < 1e-6
            assert "immutable" in response.headers["cache-control"]
            assert event["step"] >= 1 if "step" in event else event["question"]  # a tick, or an effect check

        gone = await client.get(f"/v1/tasks/{task_id}/frames/{frames[-5]}")
        assert gone.status_code == 404 and gone.headers["content-type"] == "application/problem+json"
        assert "only the last 4 frames" in gone.json()["detail"]
        assert (await client.get("/v1/tasks/nope/frames/0")).status_code == 404
        negative = await client.get(f"/v1/tasks/{task_id}/frames/-1")
        assert negative.status_code == 422 and negative.json()["errors"][0]["field"] == "path.frame"


async def test_ground_truth_episodes_judge_no_frame(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    app = create_app(settings, services=lambda request: stack.services())
    async with running_app(app) as client:
        task_id = (await client.post("/v1/tasks", json={**STACK, "detector": "oracle"})).json()["id"]
        await wait_status(client, task_id, {"succeeded", "failed"})
        events = parse_sse((await client.get(f"/v1/tasks/{task_id}/events")).text)
        ticks = [e["data"]["data"] for e in events if e["event"] == "detector_tick"]
        assert ticks and not any("frame" in t for t in ticks)
        assert (await client.get(f"/v1/tasks/{task_id}/frames/0")).status_code == 404


async def test_the_dashboard_is_served_by_the_orchestrator(fake_stack, settings):
    stack = fake_stack()
    app = create_app(settings, services=lambda request: stack.services())
    async with running_app(app) as client:
        root = await client.get("/", follow_redirects=False)
        assert root.status_code == 307 and root.headers["location"] == "/ui/"
        page = await client.get("/ui/")
        assert page.status_code == 200 and '<script type="module" src="app.js">' in page.text
        for module in ("app.js", "api.js", "submit.js", "tasks.js", "view.js", "style.css"):
            assert (await client.get(f"/ui/{module}")).status_code == 200, module


async def test_no_frame_is_kept_with_frames_kept_zero(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    app = create_app(settings.model_copy(update={"frames_kept": 0}), services=lambda request: stack.services())
    async with running_app(app) as client:
        task_id = (await client.post("/v1/tasks", json=STACK)).json()["id"]
        assert (await wait_status(client, task_id, {"succeeded", "failed"}))["status"] == "succeeded"
        events = parse_sse((await client.get(f"/v1/tasks/{task_id}/events")).text)
        ticks = [e["data"]["data"] for e in events if e["event"] == "detector_tick"]
        assert ticks and not any("frame" in t for t in ticks)
        assert (await client.get(f"/v1/tasks/{task_id}/frames/0")).status_code == 404


async def test_the_success_detector_names_its_frames_too(fake_stack, settings):
    stack = fake_stack(sim=FakeSim(drop_at_s=[1.1]))
    app = create_app(settings, services=lambda request: stack.services())
    async with running_app(app) as client:
        body = {**STACK, "policy": "repeat", **PICK_PLACE}  # repeat asks the success detector after each unit
        task_id = (await client.post("/v1/tasks", json=body)).json()["id"]
        await wait_status(client, task_id, {"succeeded", "failed"})
        events = parse_sse((await client.get(f"/v1/tasks/{task_id}/events")).text)
        checks = [e["data"]["data"] for e in events if e["event"] == "success_check"]
        assert checks and all(isinstance(c["frame"], int) for c in checks)
        response = await client.get(f"/v1/tasks/{task_id}/frames/{checks[-1]['frame']}")
        assert response.status_code == 200 and response.content.startswith(b"FAKE")
