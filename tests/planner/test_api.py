"""The planner service over HTTP (in-process, lifespan entered)."""

import pytest

from language.goals import parse_goal
from services.common.testing import running_app
from services.planner.config import PlannerSettings
from services.planner.main import create_app
from services.planner.tasks import vocabulary
from tests.planner.conftest import D3_INSTRUCTION


def body(history: list[dict] | None = None) -> dict:
    skills, constraints = vocabulary(parse_goal(D3_INSTRUCTION))
    return {
        "instruction": D3_INSTRUCTION,
        "scene": "tabletop",
        "admissible_skills": skills,
        "admissible_constraints": constraints,
        "history": history or [],
    }


@pytest.fixture
async def client():
    async with running_app(create_app(PlannerSettings(backend="symbolic", include_prompt=True))) as c:
        yield c


async def test_plan_returns_step_constraints_and_model_work(client):
    r = await client.post("/v1/plan", json=body())
    assert r.status_code == 200
    data = r.json()
    assert data["step"] == "Pick the red block" and data["done"] is False
    assert data["constraints"] == ["The robot is holding red block"]
    assert data["backend"] == "symbolic" and data["model"] == "symbolic-planner" and data["latency_ms"] >= 0
    assert data["prompt"].endswith("Task: Stack blocks in the order of brown, red, and green. (1)")


async def test_re_plan_over_http_after_detector_report(client, d3_history):
    r = await client.post("/v1/plan", json=body([e.model_dump() for e in d3_history]))
    assert r.status_code == 200
    assert r.json()["step"] == "Pick the red block"


async def test_full_plan_over_http(client):
    r = await client.post("/v1/plan/full", json={k: v for k, v in body().items() if k != "history"})
    assert r.status_code == 200
    assert [s["step"] for s in r.json()["steps"]][-1] == "Done"


async def test_misspelt_field_is_a_422_problem_naming_it(client):
    payload = body()
    payload["histroy"] = []
    r = await client.post("/v1/plan", json=payload)
    assert r.status_code == 422
    assert r.headers["content-type"].startswith("application/problem+json")
    assert any("histroy" in e["field"] for e in r.json()["errors"])


async def test_unknown_feedback_kind_is_a_422_naming_it(client):
    payload = body([{"step": "Pick the red block", "feedback": [{"kind": "rumour", "text": "x"}]}])
    r = await client.post("/v1/plan", json=payload)
    assert r.status_code == 422
    assert any(e["field"].endswith("feedback.0.kind") for e in r.json()["errors"])


async def test_unknown_instruction_is_a_422_problem(client):
    payload = body()
    payload["instruction"] = "Juggle the spoons"
    r = await client.post("/v1/plan", json=payload)
    assert r.status_code == 422
    assert r.json()["errors"][0]["field"] == "instruction"


async def test_readyz_names_backend_and_model(client):
    r = await client.get("/readyz")
    assert r.status_code == 200 and r.json()["backend"] == "symbolic"


def test_unknown_backend_fails_at_settings_with_the_valid_names():
    with pytest.raises(ValueError, match="valid: hf, openai, symbolic"):
        PlannerSettings(backend="gpt5")
