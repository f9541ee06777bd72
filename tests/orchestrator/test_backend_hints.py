"""A task's ``backends`` hints on the real planner: honoured when they name the backend it runs,
refused with a 422 naming the field otherwise (a service loads one backend when it starts)."""

from orchestrator.main import create_app
from orchestrator.stack import open_stack
from services.common.testing import running_app

TASK = {
    "task": "stack_in_order",
    "instruction": "Stack blocks in the order of blue, red, and green",
    "detector": "oracle",
}


async def test_a_hint_naming_the_running_backend_is_honoured_and_another_refused(settings):
    async with open_stack(settings, include=["planner", "sim"]) as services:
        app = create_app(settings, services=lambda request: services)
        async with running_app(app) as client:
            honoured = await client.post("/v1/tasks", json={**TASK, "backends": {"planner": "symbolic"}})
            other = await client.post("/v1/tasks", json={**TASK, "backends": {"planner": "hf"}})
            detector = await client.post("/v1/tasks", json={**TASK, "backends": {"detector": "compact"}})
            listed = (await client.get("/v1/tasks")).json()["tasks"]
    assert honoured.status_code == 202, honoured.text
    assert other.status_code == 422 and detector.status_code == 422
    assert other.headers["content-type"] == "application/problem+json"
    [error] = other.json()["errors"]
    assert error["field"] == "body.backends.planner"
    assert "'symbolic'" in error["reason"] and "PLANNER_BACKEND" in error["reason"]
    assert detector.json()["errors"][0]["field"] == "body.backends.detector"
    assert "oracle" in detector.json()["errors"][0]["reason"]
    assert [t["id"] for t in listed] == [honoured.json()["id"]]  # a refused task is not stored


async def test_a_scene_the_detector_was_not_trained_on_is_refused_before_the_episode(settings):
    """The detector's /readyz lists the scenes its weights were trained on: a task of another scene
    is refused with a 422 naming body.scene (its frames would all be refused), not started."""
    from services.detector.config import DetectorSettings
    from services.detector.main import create_app as detector_app

    room = {"scene": "room", "task": "move_box", "instruction": "Move the red box from place A to place B"}
    tabletop_only = detector_app(DetectorSettings(scene_models={}, throughput_probe=False))
    async with open_stack(settings, include=["planner", "detector"], apps={"detector": tabletop_only}) as services:
        app = create_app(settings, services=lambda request: services)
        async with running_app(app) as client:
            refused = await client.post("/v1/tasks", json=room)
            oracle = await client.post("/v1/tasks", json={**room, "detector": "oracle"})
            ids = [t["id"] for t in (await client.get("/v1/tasks")).json()["tasks"]]
    assert refused.status_code == 422 and refused.headers["content-type"] == "application/problem+json"
    [error] = refused.json()["errors"]
    assert error["field"] == "body.scene"
    assert "trained on tabletop frames only, not room" in error["reason"], error
    assert oracle.status_code == 202, oracle.text  # an oracle episode asks no detector
    assert ids == [oracle.json()["id"]]  # the refused task was never stored


async def test_a_room_task_is_accepted_by_the_default_detector_that_has_room_weights(settings):
    from services.detector.config import DetectorSettings
    from services.detector.main import create_app as detector_app

    room = {"scene": "room", "task": "move_box", "instruction": "Move the red box from place A to place B"}
    default = detector_app(DetectorSettings(throughput_probe=False))
    async with open_stack(settings, include=["planner", "sim", "detector"], apps={"detector": default}) as services:
        app = create_app(settings, services=lambda request: services)
        async with running_app(app) as client:
            accepted = await client.post("/v1/tasks", json={**room, "time_limit_s": 1.0})
            await client.delete(f"/v1/tasks/{accepted.json()['id']}")
    assert accepted.status_code == 202, accepted.text
