"""The room scene behind the sim's HTTP API, and the room demo that drives it."""

import cv2
import numpy as np
import pytest

from schemas.sim import SessionInfo, SkillStatus, StepResponse
from schemas.tasks import Disturbances, TaskParams, TaskSpec
from services.common.testing import running_app
from services.sim.config import SimSettings
from services.sim.demo import run_expert_episode as run_room_episode
from services.sim.main import create_app

MOVE_BOX = {"task": "move_box", "params": {"box": "green"}, "seed": 2}


@pytest.fixture
async def client():
    async with running_app(create_app(SimSettings(max_sessions=3))) as c:
        yield c


def _problem_field(r, status: int) -> str:
    assert r.status_code == status, r.text
    assert r.headers["content-type"].startswith("application/problem+json")
    return r.json()["errors"][0]["field"]


async def test_room_session_over_http(client):
    r = await client.post("/v1/sessions", json=MOVE_BOX)
    assert r.status_code == 201, r.text
    info = SessionInfo.model_validate(r.json())
    assert info.scene == "room" and info.instruction == "Move the green box from place A to place B"
    assert info.cameras[0] == "first_person"
    assert {"Go to place A", "Pick up green box", "Put green box on place B", "Stand still"} <= set(
        info.admissible_skills
    )
    assert "The green box is on place B" in info.admissible_constraints
    sid = info.session_id

    frame = await client.get(f"/v1/sessions/{sid}/frame", params={"camera": "first_person"})
    assert frame.status_code == 200 and frame.headers["content-type"] == "image/jpeg"
    image = cv2.imdecode(np.frombuffer(frame.content, np.uint8), cv2.IMREAD_COLOR)
    assert image.shape == (224, 224, 3)

    status = SkillStatus.model_validate(
        (await client.post(f"/v1/sessions/{sid}/skill", json={"skill": "Go to place A"})).json()
    )
    while status.state == "running":
        step = StepResponse.model_validate((await client.post(f"/v1/sessions/{sid}/step", json={"dt_s": 0.2})).json())
        status = step.skill
    assert status.state == "succeeded"
    checked = (
        await client.post(f"/v1/sessions/{sid}/check", json={"constraints": ["The robot is near place A"]})
    ).json()
    assert checked["results"][0]["satisfied"] is True


async def test_room_bad_input_is_a_problem_naming_the_field(client):
    r = await client.post("/v1/sessions", json={"task": "move_box", "params": {"box": "pink"}})
    assert _problem_field(r, 422) == "body.params.box"
    sid = (await client.post("/v1/sessions", json=MOVE_BOX)).json()["session_id"]
    r = await client.post(f"/v1/sessions/{sid}/skill", json={"skill": "Go to the kitchen"})
    assert _problem_field(r, 422) == "body.skill"
    r = await client.post(f"/v1/sessions/{sid}/check", json={"constraints": ["The robot is holding place A"]})
    assert _problem_field(r, 422).startswith("body.constraints")


async def test_room_demo_monitors_and_recovers_from_an_obstacle(client):
    spec = TaskSpec(
        task="obstacle_avoidance",
        seed=1,
        params=TaskParams(finish_distance_m=10),
        disturbances=Disturbances(obstacle_density=1.0),
    )
    result = await run_room_episode(client, spec)
    assert result["success"]
    assert result["camera"] == "first_person"
    assert result["violations"] >= 1
    kinds = [e["kind"] for e in result["events"]]
    assert "obstacle_appeared" in kinds and "collision" not in kinds
    assert [s["skill"] for s in result["skills"]][:2] == ["Go forward", "Turn left"]
    assert result["frames"] >= result["sim_time_s"] / 0.2 - len(result["skills"])
