"""Wrong types, extra fields and oversized bodies sent to any service get a 4xx problem naming the field or limit."""

import json

import pytest

from services.common.testing import running_app

FRAME_PNG = bytes.fromhex(
    "89504e470d0a1a0a0000000d4948445200000001000000010802000000907753de"
    "0000000c4944415408d763f8cfc000000301010018dd8db00000000049454e44ae426082"
)


def _planner():
    from services.planner.config import PlannerSettings
    from services.planner.main import create_app

    return create_app(PlannerSettings(backend="symbolic", max_body_bytes=64 * 1024))


def _sim():
    from services.sim.config import SimSettings
    from services.sim.main import create_app

    return create_app(SimSettings(max_body_bytes=64 * 1024))


def _detector():
    from services.detector.config import DetectorSettings
    from services.detector.main import create_app

    return create_app(DetectorSettings(max_body_bytes=64 * 1024))


def _orchestrator(tmp_path):
    from orchestrator.config import OrchestratorSettings
    from orchestrator.main import create_app

    return create_app(OrchestratorSettings(db_path=str(tmp_path / "tasks.sqlite3"), max_body_bytes=64 * 1024))


PLAN = {
    "instruction": "Stack blocks in the order of blue, red, and green",
    "scene": "tabletop",
    "admissible_skills": ["Pick the red block", "Done"],
}
TASK = {"task": "stack_in_order", "seed": 1}
OVERSIZED = "x" * (128 * 1024)

# service → (route, request kind, valid body, (wrong-type body, its field), (extra-field body, its field))
CASES = {
    "planner": (
        "/v1/plan",
        "json",
        PLAN,
        ({**PLAN, "instruction": 5}, "body.instruction"),
        ({**PLAN, "colour": "red"}, "body.colour"),
    ),
    "sim": (
        "/v1/sessions",
        "json",
        TASK,
        ({**TASK, "seed": "three"}, "body.seed"),
        ({**TASK, "colour": "red"}, "body.colour"),
    ),
    "orchestrator": (
        "/v1/tasks",
        "json",
        TASK,
        ({**TASK, "ensemble_k": "two"}, "body.ensemble_k"),
        ({**TASK, "colour": "red"}, "body.colour"),
    ),
    "detector": (
        "/v1/detect",
        "multipart",
        {"constraints": ["The robot is holding red block"]},
        ({"constraints": "The robot is holding red block"}, "request.constraints"),
        ({"constraints": ["The robot is holding red block"], "colour": "red"}, "request.colour"),
    ),
}


def _app(service, tmp_path):
    return (
        {"planner": _planner, "sim": _sim, "detector": _detector}[service]()
        if service != "orchestrator"
        else _orchestrator(tmp_path)
    )


async def _post(client, route, kind, body):
    if kind == "json":
        payload = body if isinstance(body, str) else json.dumps(body)
        return await client.post(route, content=payload, headers={"content-type": "application/json"})
    return await client.post(
        route,
        files={"frame": ("f.png", FRAME_PNG, "image/png")},
        data={"request": body if isinstance(body, str) else json.dumps(body)},
    )


def _assert_problem(response, status_range, field):
    assert response.status_code in status_range, response.text
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["status"] == response.status_code and problem["title"]
    assert field in [e["field"] for e in problem["errors"]], problem


@pytest.mark.parametrize("service", sorted(CASES))
async def test_every_service_names_the_bad_field_or_limit(service, tmp_path):
    route, kind, _valid, (wrong, wrong_field), (extra, extra_field) = CASES[service]
    async with running_app(_app(service, tmp_path)) as client:
        wrong_type = await _post(client, route, kind, wrong)
        extra_field_response = await _post(client, route, kind, extra)
        oversized = await _post(client, route, kind, OVERSIZED if kind == "json" else {"constraints": [OVERSIZED]})
    _assert_problem(wrong_type, (422,), wrong_field)
    _assert_problem(extra_field_response, (422,), extra_field)
    _assert_problem(oversized, (413,), "body")
    assert "max_body_bytes=65536" in oversized.json()["errors"][0]["reason"]


@pytest.mark.parametrize("value", [0, 1, "true"])
async def test_a_boolean_field_takes_only_a_json_boolean(value, tmp_path):
    task = {**TASK, "instruction": "Stack blocks in the order of blue, red, and green"}
    async with running_app(_orchestrator(tmp_path)) as orchestrator, running_app(_sim()) as sim:
        filmed = await _post(orchestrator, "/v1/tasks", "json", {**task, "record_video": value})
        unseen = await _post(sim, "/v1/sessions", "json", {**TASK, "params": {"unseen": value}})
    _assert_problem(filmed, (422,), "body.record_video")
    _assert_problem(unseen, (422,), "body.params.unseen")
