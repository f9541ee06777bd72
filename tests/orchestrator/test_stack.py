"""The one service stack builder (orchestrator/stack.py) and the client protocols the engine is typed with."""

import httpx
import pytest

from orchestrator.clients import (
    DetectorClient,
    HttpDetectorClient,
    HttpPlannerClient,
    HttpSimClient,
    HttpSimSession,
    PlannerClient,
    RetryPolicy,
    SimClient,
    SimSession,
)
from orchestrator.config import OrchestratorSettings
from orchestrator.stack import (
    POOL_LIMITS,
    SERVICES,
    CallPolicy,
    clients_over,
    configured_urls,
    needed_services,
    open_stack,
)
from schemas.sim import SessionCreate
from tests.orchestrator.conftest import run_episode, stack_task
from tests.orchestrator.fakes import FakeDetector, FakePlanner, FakeSim


def _fake_apps() -> dict:
    sim = FakeSim()
    return {"planner": FakePlanner().app, "detector": FakeDetector(sim).app, "sim": sim.app}


def test_the_call_policy_is_the_settings_timeouts_and_retries():
    settings = OrchestratorSettings(
        db_path=":memory:",
        planner_timeout_s=7,
        detector_timeout_s=3,
        sim_timeout_s=4,
        retries=5,
        backoff_base_s=0.01,
        backoff_max_s=0.5,
    )
    policy = CallPolicy.from_settings(settings)
    assert policy.timeouts_s == {"planner": 7, "detector": 3, "sim": 4}
    assert policy.retry == RetryPolicy(5, 0.01, 0.5)
    services = clients_over({name: httpx.AsyncClient() for name in SERVICES}, policy)
    assert (services.planner.timeout_s, services.detector.timeout_s, services.sim.timeout_s) == (7, 3, 4)
    assert services.planner.retry is services.detector.retry is services.sim.retry is policy.retry


async def test_without_a_planner_timeout_a_plan_gets_the_planners_own():
    from services.common.testing import running_app
    from services.planner.config import PlannerSettings
    from services.planner.main import create_app

    policy = CallPolicy.from_settings(OrchestratorSettings(db_path=":memory:"))
    assert policy.timeouts_s["planner"] is None
    async with running_app(create_app(PlannerSettings(backend="symbolic"))) as http:
        planner = clients_over({"planner": http}, policy).planner
        assert await planner.plan_timeout_s() == 10.0
    configured = clients_over({"planner": httpx.AsyncClient()}, CallPolicy.uniform(7, policy.retry)).planner
    assert await configured.plan_timeout_s() == 7, "a configured timeout is never asked for"


def test_needed_services_and_configured_urls():
    assert needed_services("service") == SERVICES
    assert "detector" not in needed_services("oracle")
    settings = OrchestratorSettings(db_path=":memory:", sim_url="http://sim.example:9")
    assert configured_urls(settings)["sim"] == "http://sim.example:9"


async def test_open_stack_on_prebuilt_apps_runs_an_episode(settings):
    async with open_stack(settings, apps=_fake_apps(), wait_ready=False) as services:
        assert isinstance(services.planner, HttpPlannerClient)
        assert isinstance(services.detector, HttpDetectorClient)
        assert isinstance(services.sim, HttpSimClient)
        _, result = await run_episode(stack_task(), services, settings)
    assert result.success, result.ended_reason


async def test_open_stack_leaves_out_what_is_not_included(settings):
    async with open_stack(settings, apps=_fake_apps(), include=needed_services("oracle"), wait_ready=False) as services:
        assert services.detector is None
        _, result = await run_episode(stack_task(detector="oracle"), services, settings)
    assert result.success, result.ended_reason


async def test_a_service_given_by_url_gets_a_pooled_client(settings):
    async with open_stack(settings, urls={"planner": "http://planner.example:1"}, include=("planner",)) as services:
        http = services.planner.http
        assert str(http.base_url) == "http://planner.example:1"
        assert http._transport._pool._max_connections == POOL_LIMITS.max_connections
        assert services.sim is None and services.detector is None
    assert http.is_closed


async def test_open_stack_refuses_an_unknown_service(settings):
    with pytest.raises(ValueError, match="unknown service"):
        async with open_stack(settings, include=("planner", "llm")):
            pass


async def test_the_http_clients_and_the_wrappers_satisfy_the_protocols(settings):
    from evaluation.consistency import ConsistencyProbe, _ComparingDetector, _ComparingPlanner, _ComparingSim
    from orchestrator.films.recorder import EpisodeVideoRecorder, recording_services

    spec = SessionCreate.model_validate(stack_task().model_dump(include=set(SessionCreate.model_fields)))
    async with open_stack(settings, apps=_fake_apps(), wait_ready=False) as services:
        assert isinstance(services.planner, PlannerClient)
        assert isinstance(services.detector, DetectorClient)
        assert isinstance(services.sim, SimClient)
        session = await services.sim.create_session(spec)
        assert isinstance(session, HttpSimSession) and isinstance(session, SimSession)
        await session.close()

        probe = ConsistencyProbe()
        assert isinstance(_ComparingPlanner(services.planner, services.planner, probe), PlannerClient)
        assert isinstance(_ComparingDetector(services.detector, probe), DetectorClient)
        compared = _ComparingSim(services.sim, probe)
        assert isinstance(compared, SimClient)
        filmed = recording_services(services, EpisodeVideoRecorder()).sim
        assert isinstance(filmed, SimClient)
        for wrapper in (compared, filmed):
            session = await wrapper.create_session(spec)
            assert isinstance(session, SimSession)
            await session.close()


def test_doremi_runs_openai_flags_set_the_in_process_planners_settings():
    import argparse

    from orchestrator.cli import register
    from orchestrator.stack import service_app
    from services.planner.cli import planner_overrides

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(
        ["run", "--task", "pick_place", "--openai-base-url", "http://llm.test/v1", "--openai-model", "m-1"]
    )
    app = service_app("planner", "openai", planner_overrides(args, None))
    assert app.state.settings.openai_base_url == "http://llm.test/v1" and app.state.settings.openai_model == "m-1"
    assert app.state.settings.backend == "openai"


async def test_an_in_process_detector_takes_its_settings_table_5_the_tabletop_weights_in_the_room(settings):
    import json

    from evaluation.suites import TABLETOP_WEIGHTS_IN_THE_ROOM
    from services.detector.config import DEFAULT_COMPACT_WEIGHTS

    frame = sorted((DEFAULT_COMPACT_WEIGHTS.parent / "splits" / "room" / "frames" / "test").glob("*.jpg"))[0]
    request = {"constraints": ["The robot is holding the apple"], "scene": "room"}
    answers = {}
    for column, own in (("room weights", None), ("tabletop weights", TABLETOP_WEIGHTS_IN_THE_ROOM["detector"])):
        async with open_stack(settings, include=["detector"], detector_settings=own) as services:
            http = services.detector.http
            r = await http.post(
                "/v1/detect",
                files={"frame": ("f.jpg", frame.read_bytes(), "image/jpeg")},
                data={"request": json.dumps(request)},
            )
            assert r.status_code == 200, r.text
            answers[column] = r.json()
    tabletop = json.loads((DEFAULT_COMPACT_WEIGHTS / "compact.json").read_text())["training"]["name"]
    assert answers["tabletop weights"]["model"].startswith(tabletop) and answers["tabletop weights"]["warnings"]
    assert tabletop not in answers["room weights"]["model"] and answers["room weights"]["warnings"] == []
