"""The sim's HTTP API in process: the contract the orchestrator codes against."""

import asyncio

import cv2
import numpy as np
import pytest

from schemas.sim import CheckResponse, SessionInfo, SessionList, SkillStatus, StateResponse, StepResponse
from services.common.testing import running_app
from services.sim.config import SimSettings
from services.sim.main import create_app

STACK = {"task": "stack_in_order", "params": {"blocks": ["blue", "red", "green"]}, "seed": 3}


@pytest.fixture
async def client():
    async with running_app(create_app(SimSettings(max_sessions=3))) as c:
        yield c


async def _create(client, body=STACK) -> SessionInfo:
    r = await client.post("/v1/sessions", json=body)
    assert r.status_code == 201, r.text
    return SessionInfo.model_validate(r.json())


async def _run(client, sid: str, skill: str) -> tuple[SkillStatus, list]:
    r = await client.post(f"/v1/sessions/{sid}/skill", json={"skill": skill})
    assert r.status_code == 200, r.text
    status, events = SkillStatus.model_validate(r.json()), []
    while status.state == "running":
        step = StepResponse.model_validate((await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 0.2})).json())
        status, events = step.skill, events + step.events
    return status, events


def _problem(r, status: int, field: str | None = None) -> dict:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    body = r.json()
    if field is not None:
        assert [e["field"] for e in body["errors"]] == [field], body
    return body


async def test_session_lifecycle_through_a_stack(client):
    info = await _create(client)
    assert info.scene == "tabletop" and info.instruction == "Stack blocks in the order of blue, red, and green"
    assert {"blue block", "red block", "green block", "fixture", "table"} <= set(info.objects)
    assert "Place the red block on the blue block" in info.admissible_skills
    assert "Place the red block in the fixture" in info.admissible_skills
    assert "Place the red block on the table" in info.admissible_skills
    assert "The robot is holding red block" in info.admissible_constraints
    assert info.cameras == ["front", "wrist"] and info.physics_dt_s == 0.002
    assert SessionList.model_validate((await client.get("/v1/sessions")).json()).sessions == [info.session_id]
    assert SessionInfo.model_validate((await client.get(f"/v1/sessions/{info.session_id}")).json()) == info

    sid = info.session_id
    kinds = []
    for skill in (
        "Pick the red block",
        "Place the red block on the blue block",
        "Pick the green block",
        "Place the green block on the red block",
    ):
        status, events = await _run(client, sid, skill)
        assert status.state == "succeeded", status
        kinds += [(e.kind, e.object) for e in events]
    assert ("grasped", "red block") in kinds and ("released", "green block") in kinds
    assert ("skill_succeeded", None) in kinds
    state = StateResponse.model_validate((await client.get(f"/v1/sessions/{sid}/state")).json())
    assert state.goal_satisfied and state.held is None and state.sim_time_s > 4.0
    on = {(p.name, tuple(p.args)): p.value for p in state.predicates}
    assert on[("on", ("red block", "blue block"))] and on[("on", ("green block", "red block"))]
    check = CheckResponse.model_validate(
        (
            await client.post(
                f"/v1/sessions/{sid}/check",
                json={"constraints": ["the green block is on the red block", "The robot is holding red block"]},
            )
        ).json()
    )
    assert [r.satisfied for r in check.results] == [True, False]
    assert (await client.delete(f"/v1/sessions/{sid}")).status_code == 204
    _problem(await client.get(f"/v1/sessions/{sid}/state"), 404)
    _problem(await client.delete(f"/v1/sessions/{sid}"), 404)


async def test_frames_are_images_with_their_sim_time(client):
    sid = (await _create(client)).session_id
    await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 0.4})
    r = await client.get(f"/v1/sessions/{sid}/frame")
    assert r.status_code == 200 and r.headers["content-type"] == "image/jpeg"
    assert float(r.headers["x-sim-time-s"]) == pytest.approx(0.4)
    image = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (224, 224, 3)
    r = await client.get(
        f"/v1/sessions/{sid}/frame", params={"camera": "wrist", "width": 96, "height": 64, "format": "png"}
    )
    assert r.headers["content-type"] == "image/png"
    image = cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (64, 96, 3) and image.std() > 1.0
    _problem(await client.get(f"/v1/sessions/{sid}/frame", params={"camera": "ceiling"}), 422, "query.camera")
    _problem(await client.get(f"/v1/sessions/{sid}/frame", params={"format": "gif"}), 422, "query.format")


async def test_joined_cameras_give_their_views_side_by_side_from_one_instant(client):
    sid = (await _create(client)).session_id
    await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 0.4})

    async def png(camera: str) -> np.ndarray:
        r = await client.get(
            f"/v1/sessions/{sid}/frame", params={"camera": camera, "width": 96, "height": 64, "format": "png"}
        )
        assert r.status_code == 200, r.text
        return cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)

    both, front, wrist = await png("front+wrist"), await png("front"), await png("wrist")
    assert both.shape == (64, 192, 3)
    np.testing.assert_array_equal(both[:, :96], front)
    np.testing.assert_array_equal(both[:, 96:], wrist)
    assert not np.array_equal(front, wrist)
    body = _problem(
        await client.get(f"/v1/sessions/{sid}/frame", params={"camera": "front+ceiling"}), 422, "query.camera"
    )
    assert "'ceiling'" in body["detail"] and "'+'" in body["detail"]


async def _front_rgb(client, sid: str) -> np.ndarray:
    r = await client.get(f"/v1/sessions/{sid}/frame", params={"format": "png"})
    return cv2.imdecode(np.frombuffer(r.content, np.uint8), cv2.IMREAD_COLOR)[..., ::-1].astype(int)


def _pixels_near(rgb: np.ndarray, color: tuple[float, float, float], radius: float = 90) -> int:
    return int((np.linalg.norm(rgb - np.array(color) * 255, axis=-1) < radius).sum())


async def test_front_frame_tells_the_blocks_the_arm_and_the_fixture_apart(client):
    """Each block shows as a patch of its own colour in a 224×224 front frame, beside the arm and the fixture."""
    from services.sim.objects.colors import COLORS
    from services.sim.robots.ur5e import JOINT_RGBA
    from services.sim.scenes.tabletop_model import FIXTURE_RGBA

    info = await _create(client)
    rgb = await _front_rgb(client, info.session_id)
    for block in (o for o in info.objects if o.endswith(" block")):
        assert _pixels_near(rgb, COLORS[block.split()[0]], 60) >= 20, f"the {block} is not visible"
    assert _pixels_near(rgb, FIXTURE_RGBA, 40) >= 30, "the fixture is not visible"
    joint = tuple(float(v) for v in JOINT_RGBA.split()[:3])
    assert _pixels_near(rgb, joint, 60) >= 200, "the arm is not visible"
    # The held block stays in view while the arm carries it.
    await _run(client, info.session_id, "Pick the red block")
    assert _pixels_near(await _front_rgb(client, info.session_id), COLORS["red"], 60) >= 20


async def test_skill_errors_are_problems(client):
    sid = (await _create(client)).session_id
    body = _problem(
        await client.post(f"/v1/sessions/{sid}/skill", json={"skill": "Pick the magenta block"}), 422, "body.skill"
    )
    assert "unknown object" in body["detail"]
    _problem(await client.post(f"/v1/sessions/{sid}/skill", json={"skill": "Dance the tango"}), 422, "body.skill")
    _problem(await client.post(f"/v1/sessions/{sid}/skill", json={"skill": ""}), 422, "body.skill")
    _problem(await client.post(f"/v1/sessions/{sid}/skill", json={"skil": "Pick the red block"}), 422)
    # an unmet precondition is no error: the place runs open loop (C.1), and the step's events
    # record the sim's reason as ground truth
    status, events = await _run(client, sid, "Place the red block on the blue block")
    assert status.state == "succeeded"
    [unmet] = [e for e in events if e.kind == "precondition_unmet"]
    assert "not holding" in unmet.detail["reason"] and unmet.detail["skill"] == "Place the red block on the blue block"
    assert (await client.post(f"/v1/sessions/{sid}/skill", json={"skill": "Pick the red block"})).json()[
        "state"
    ] == "running"
    body = _problem(await client.post(f"/v1/sessions/{sid}/skill", json={"skill": "Pick the green block"}), 409)
    assert "running" in body["detail"]
    aborted = (await client.post(f"/v1/sessions/{sid}/abort")).json()
    assert aborted["skill"]["state"] == "aborted"
    assert (await client.post(f"/v1/sessions/{sid}/abort")).json()["skill"]["state"] == "idle"


async def test_constraint_and_spec_errors_name_the_field(client):
    sid = (await _create(client)).session_id
    body = _problem(
        await client.post(
            f"/v1/sessions/{sid}/check", json={"constraints": ["The robot is holding red block", "banana split"]}
        ),
        422,
        "body.constraints.1",
    )
    assert "banana split" in body["detail"]
    _problem(await client.post(f"/v1/sessions/{sid}/check", json={"constraints": []}), 422, "body.constraints")
    _problem(await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 0}), 422, "body.dt_s")
    _problem(
        await client.post("/v1/sessions", json={"task": "stack_in_order", "params": {"blocks": ["red", "plaid"]}}),
        422,
        "body.params.blocks",
    )
    _problem(await client.post("/v1/sessions", json={"task": "pick_place", "scene": "room"}), 422)
    _problem(await client.post("/v1/sessions/nope/step", json={"dt_s": 0.1}), 404)


async def test_sessions_are_isolated_and_run_concurrently(client):
    a, b = await asyncio.gather(_create(client), _create(client, {**STACK, "seed": 4}))
    (sa, _), (sb, _) = await asyncio.gather(
        _run(client, a.session_id, "Pick the red block"), _run(client, b.session_id, "Pick the green block")
    )
    assert sa.state == sb.state == "succeeded"
    held = await asyncio.gather(*(client.get(f"/v1/sessions/{s}/state") for s in (a.session_id, b.session_id)))
    assert [h.json()["held"] for h in held] == ["red block", "green block"]
    await _create(client)
    _problem(await client.post("/v1/sessions", json=STACK), 429)


async def test_concurrent_requests_on_one_session_are_serialised(client):
    sid = (await _create(client)).session_id
    await client.post(f"/v1/sessions/{sid}/skill", json={"skill": "Pick the red block"})
    steps = await asyncio.gather(
        *(client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 0.1}) for _ in range(8)),
        *(client.get(f"/v1/sessions/{sid}/frame") for _ in range(4)),
    )
    times = sorted(r.json()["sim_time_s"] for r in steps[:8])
    assert times == pytest.approx([0.1 * (i + 1) for i in range(8)])
    assert all(r.status_code == 200 for r in steps[8:])


async def test_readiness_and_metrics(client):
    ready = (await client.get("/readyz")).json()
    assert ready["backend"] == "mujoco" and "tabletop" in ready["scenes"]
    sid = (await _create(client)).session_id
    await _run(client, sid, "Pick the red block")
    await client.delete(f"/v1/sessions/{sid}")
    text = (await client.get("/metrics")).text
    assert "doremi_http_requests_total" in text
    assert 'doremi_sim_sessions_total{action="opened",service="sim"} 1.0' in text
    assert 'doremi_sim_sessions_total{action="closed",service="sim"} 1.0' in text
    assert 'doremi_sim_events_total{kind="grasped",service="sim"} 1.0' in text
    assert "doremi_sim_seconds_total" in text


async def test_expired_sessions_are_closed_when_a_new_one_opens():
    app = create_app(SimSettings(max_sessions=1, session_lease_s=0.05))
    async with running_app(app) as client:
        stale = (await _create(client)).session_id
        await asyncio.sleep(0.1)
        fresh = (await _create(client)).session_id
        assert (await client.get("/v1/sessions")).json()["sessions"] == [fresh]
        _problem(await client.get(f"/v1/sessions/{stale}"), 404)


async def test_a_session_its_owner_stopped_stepping_is_reaped_after_its_lease():
    app = create_app(SimSettings(session_lease_s=1.0))  # the reaper looks every 0.25 s
    async with running_app(app) as client:
        kept, abandoned = (await _create(client)).session_id, (await _create(client)).session_id
        renewals = 0
        while abandoned in (await client.get("/v1/sessions")).json()["sessions"]:
            assert renewals < 400, "the abandoned session outlived many leases"
            step = await client.post(f"/v1/sessions/{kept}/step", json={"dt_s": 0.01})
            assert step.status_code == 200, step.text
            renewals += 1
            await asyncio.sleep(0.02)
        assert (await client.get("/v1/sessions")).json()["sessions"] == [kept]
        _problem(await client.get(f"/v1/sessions/{abandoned}"), 404)
        # The reaper takes a session off the list, closes it and its renderers, then counts it: the
        # count may come a moment after the list (it did under load), so wait for it, boundedly.
        closed = 'doremi_sim_sessions_total{action="closed",service="sim"} 1.0'
        for _ in range(100):
            if closed in (await client.get("/metrics")).text:
                break
            await asyncio.sleep(0.02)
        assert closed in (await client.get("/metrics")).text


async def test_a_frame_joins_at_most_max_views(client):
    sid = (await _create(client)).session_id
    four = await client.get(f"/v1/sessions/{sid}/frame", params={"camera": "+".join(["front"] * 4), "width": 32})
    assert four.status_code == 200, four.text
    assert cv2.imdecode(np.frombuffer(four.content, np.uint8), cv2.IMREAD_COLOR).shape[1] == 4 * 32
    body = _problem(
        await client.get(f"/v1/sessions/{sid}/frame", params={"camera": "+".join(["front"] * 5)}), 422, "query.camera"
    )
    assert "at most 4" in str(body)
    _problem(await client.get(f"/v1/sessions/{sid}/frame", params={"width": 1025}), 422, "query.width")


async def test_renderers_are_bounded_and_closed_with_their_session():
    app = create_app(SimSettings(max_renderers=4))
    async with running_app(app) as client:
        first, second = (await _create(client)).session_id, (await _create(client)).session_id
        for size in (16, 24, 32, 40, 48):
            r = await client.get(f"/v1/sessions/{first}/frame", params={"width": size, "height": size})
            assert r.status_code == 200, r.text
        assert app.state.renderer.cached == 4  # the least recently used size was closed
        r = await client.get(f"/v1/sessions/{second}/frame", params={"width": 16, "height": 16})
        assert r.status_code == 200 and app.state.renderer.cached == 4
        assert (await client.delete(f"/v1/sessions/{first}")).status_code == 204
        assert app.state.renderer.cached == 1
        r = await client.get(f"/v1/sessions/{second}/frame", params={"camera": "front+front+front+front"})
        assert r.status_code == 200 and app.state.renderer.cached == 4
