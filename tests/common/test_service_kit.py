"""The service kit every service is built from: problem JSON, body limit, readiness, metrics."""

import asyncio
import json
import re

import pytest
from pydantic import Field

from schemas.base import WireModel
from services.common.app import build_app
from services.common.errors import ServiceError
from services.common.registry import BackendRegistry, UnknownBackendError
from services.common.routes import service_router
from services.common.settings import ServiceSettings, SettingsError
from services.common.testing import running_app


class Echo(WireModel):
    name: str
    count: int = Field(ge=0, le=10)


def _app(load_gate: asyncio.Event | None = None, max_body_bytes: int = 2048, fail: bool = False):
    router = service_router()

    @router.post("/echo")
    async def echo(body: Echo) -> Echo:
        return body

    @router.get("/teapot")
    async def teapot() -> None:
        raise ServiceError(418, "I am a teapot", "short and stout")

    async def load(app):
        if load_gate is not None:
            await load_gate.wait()
        if fail:
            raise RuntimeError("weights missing")
        return {"backend": "fake"}

    return build_app("kit", ServiceSettings(max_body_bytes=max_body_bytes), routers=[router], load=load)


async def test_valid_request_round_trips():
    async with running_app(_app()) as client:
        r = await client.post("/v1/echo", json={"name": "a", "count": 3})
    assert r.status_code == 200
    assert r.json() == {"name": "a", "count": 3}


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ({"name": "a", "count": "many"}, "body.count"),  # wrong type
        ({"name": "a", "count": 11}, "body.count"),  # out of range
        ({"name": "a", "count": 1, "colour": "red"}, "body.colour"),  # extra field
        ({"count": 1}, "body.name"),  # missing field
    ],
)
async def test_bad_bodies_get_problem_json_naming_the_field(body, field):
    async with running_app(_app()) as client:
        r = await client.post("/v1/echo", json=body)
    assert r.status_code == 422
    assert r.headers["content-type"] == "application/problem+json"
    problem = r.json()
    assert problem["status"] == 422
    assert field in [e["field"] for e in problem["errors"]]
    assert field in problem["detail"]


async def test_oversized_body_is_refused_with_the_limit_named():
    async with running_app(_app(max_body_bytes=2048)) as client:
        r = await client.post(
            "/v1/echo",
            content=b'{"name": "' + b"x" * 5000 + b'", "count": 1}',
            headers={"content-type": "application/json"},
        )
    assert r.status_code == 413
    assert r.headers["content-type"] == "application/problem+json"
    assert "2048" in r.json()["detail"] and "max_body_bytes" in r.json()["detail"]


async def test_oversized_streamed_body_without_length_is_refused():
    async def chunks():
        for _ in range(10):
            yield b"x" * 1000

    async with running_app(_app(max_body_bytes=2048)) as client:
        r = await client.post("/v1/echo", content=chunks(), headers={"content-type": "application/json"})
    assert r.status_code == 413


async def test_unknown_route_and_method_are_problems():
    async with running_app(_app()) as client:
        missing = await client.get("/v1/nothing-here")
        wrong_method = await client.get("/v1/echo")
        teapot = await client.get("/v1/teapot")
    assert missing.status_code == 404 and missing.headers["content-type"] == "application/problem+json"
    assert "/v1/nothing-here" in missing.json()["detail"]
    assert wrong_method.status_code == 405 and wrong_method.json()["title"] == "Method not allowed"
    assert teapot.status_code == 418 and teapot.json()["detail"] == "short and stout"


async def test_readyz_is_503_until_the_backend_has_loaded():
    gate = asyncio.Event()
    app = _app(load_gate=gate)
    async with running_app(app, wait_ready=False) as client:
        assert (await client.get("/healthz")).status_code == 200
        not_ready = await client.get("/readyz")
        blocked = await client.post("/v1/echo", json={"name": "a", "count": 1})
        gate.set()
        await app.state.load_task
        ready = await client.get("/readyz")
    assert not_ready.status_code == 503 and not_ready.headers["content-type"] == "application/problem+json"
    assert not_ready.json()["extensions"] == {"load_failed": False}
    assert blocked.status_code == 503
    assert ready.status_code == 200 and ready.json()["backend"] == "fake"


async def test_failed_load_keeps_readyz_503_with_the_reason():
    app = _app(fail=True)
    async with running_app(app, wait_ready=False) as client:
        await app.state.load_task
        r = await client.get("/readyz")
    assert r.status_code == 503
    assert "weights missing" in r.json()["detail"]
    assert r.json()["extensions"] == {"load_failed": True}


async def test_metrics_count_requests_by_route_template():
    async with running_app(_app()) as client:
        await client.post("/v1/echo", json={"name": "a", "count": 1})
        await client.post("/v1/echo", json={"name": "a", "count": 99})
        text = (await client.get("/metrics")).text
    assert 'doremi_http_requests_total{method="POST",route="/v1/echo",service="kit",status="200"} 1.0' in text
    assert 'doremi_http_requests_total{method="POST",route="/v1/echo",service="kit",status="422"} 1.0' in text
    assert "doremi_http_request_seconds_bucket" in text


def test_registry_names_valid_backends_for_an_unknown_one():
    registry = BackendRegistry("planner", {"symbolic": "a:b", "hf": "c:d"})
    with pytest.raises(UnknownBackendError, match="valid: hf, symbolic"):
        registry.check("gpt5")


def test_registry_resolves_lazily():
    registry = BackendRegistry("x", {"json": "json:dumps"})
    import json

    assert registry.resolve("json") is json.dumps


async def test_a_body_of_another_media_type_gets_415_naming_the_expected_one():
    async with running_app(_app()) as client:
        r = await client.post("/v1/echo", content=b'{"name": "a", "count": 1}', headers={"content-type": "text/plain"})
    assert r.status_code == 415 and r.headers["content-type"] == "application/problem+json"
    assert "takes application/json, not text/plain" in r.json()["detail"]
    assert r.json()["errors"][0]["field"] == "content-type"


async def test_every_request_is_logged_as_one_structured_line(caplog):
    from services.common.logs import JsonFormatter

    with caplog.at_level("INFO", logger="doremi.request"):
        async with running_app(_app()) as client:
            await client.post("/v1/echo", json={"name": "a", "count": 99})
    [record] = [r for r in caplog.records if r.name == "doremi.request"]
    line = json.loads(JsonFormatter("kit").format(record))
    assert (line["method"], line["path"], line["status"], line["level"]) == ("POST", "/v1/echo", 422, "info")
    assert line["service"] == "kit" and line["duration_ms"] >= 0


async def test_docs_are_served_from_local_files():
    async with running_app(_app()) as client:
        for page in ("/docs", "/redoc"):
            html = (await client.get(page)).text
            assets = re.findall(r'(?:src|href)="([^"]+\.(?:js|css))"', html)
            assert assets, page
            for asset in assets:
                assert asset.startswith("/"), f"{page} loads {asset} from elsewhere"
                r = await client.get(asset)
                assert r.status_code == 200 and len(r.content) > 10_000, asset


def test_a_bad_setting_is_one_line_naming_the_variable_and_what_is_valid(monkeypatch):
    from services.detector.config import DetectorSettings
    from services.planner.config import PlannerSettings

    monkeypatch.setenv("PLANNER_BACKEND", "bogus")
    with pytest.raises(SettingsError) as planner:
        PlannerSettings.from_env()
    assert str(planner.value) == "PLANNER_BACKEND='bogus' is not a planner backend; valid: hf, openai, symbolic"
    monkeypatch.setenv("DETECTOR_VIOLATION_CONFIDENCE", "1.5")
    with pytest.raises(SettingsError) as detector:
        DetectorSettings.from_env()
    assert str(detector.value) == "DETECTOR_VIOLATION_CONFIDENCE=1.5: must be less than 1"


def test_a_check_across_settings_names_their_variables(monkeypatch):
    from orchestrator.config import OrchestratorSettings

    monkeypatch.setenv("ORCH_BACKOFF_BASE_S", "5")
    with pytest.raises(SettingsError, match="^ORCH_BACKOFF_MAX_S must be >= ORCH_BACKOFF_BASE_S$"):
        OrchestratorSettings.from_env()
