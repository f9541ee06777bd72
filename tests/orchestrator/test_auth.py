"""The task API with tokens: 401 without or with a wrong one, each task bound to the client that
submitted it (another client cannot read, follow, cancel or list it), and the orchestrator's own
token on its calls to a sim that asks for one."""

import asyncio

import pytest
from pydantic import SecretStr

from orchestrator.clients import ServiceCallError
from orchestrator.main import create_app
from orchestrator.stack import open_stack
from schemas.sim import SessionCreate
from services.common.settings import SettingsError
from services.common.testing import running_app
from services.sim.config import SimSettings
from services.sim.main import create_app as sim_app
from tests.orchestrator.test_api import STACK

ALICE = "alice-0123456789abcdef"
BOB = "bob-0123456789abcdef0"
ORCH = "orchestrator-0123456789abcdef"


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


@pytest.fixture
def secured(fake_stack, settings):
    stack = fake_stack()
    return create_app(
        settings.model_copy(update={"tokens": SecretStr(f"alice:{ALICE},bob:{BOB}")}),
        services=lambda request: stack.services(),
    )


async def test_every_task_route_answers_401_without_or_with_a_wrong_token(secured):
    task = "9f1c2e7d4b5a4c3e8d7f6a5b4c3d2e1f"
    routes = [
        ("POST", "/v1/tasks"),
        ("GET", "/v1/tasks"),
        ("GET", f"/v1/tasks/{task}"),
        ("DELETE", f"/v1/tasks/{task}"),
        ("GET", f"/v1/tasks/{task}/events"),
        ("GET", f"/v1/tasks/{task}/frames/0"),
        ("GET", f"/v1/tasks/{task}/video"),
    ]
    async with running_app(secured) as client:
        for method, path in routes:
            body = {"json": STACK} if method == "POST" else {}
            for headers in ({}, bearer("a-token-nobody-was-given"), {"Authorization": ALICE}):
                answer = await client.request(method, path, headers=headers, **body)
                assert answer.status_code == 401, f"{method} {path} {headers}: {answer.status_code}"
                assert answer.headers["content-type"] == "application/problem+json"
        assert await secured.state.store.list_tasks() == []  # nothing was submitted


async def test_one_client_cannot_read_follow_cancel_or_list_another_clients_task(secured):
    async with running_app(secured) as client:
        accepted = await client.post("/v1/tasks", json={**STACK, "clock": "realtime"}, headers=bearer(ALICE))
        assert accepted.status_code == 202, accepted.text
        task = accepted.json()["id"]
        async with asyncio.timeout(20):
            while (await client.get(f"/v1/tasks/{task}", headers=bearer(ALICE))).json()["status"] != "running":
                await asyncio.sleep(0.02)
        for method, path in [
            ("GET", f"/v1/tasks/{task}"),
            ("GET", f"/v1/tasks/{task}/events"),
            ("GET", f"/v1/tasks/{task}/frames/0"),
            ("GET", f"/v1/tasks/{task}/video"),
            ("DELETE", f"/v1/tasks/{task}"),
        ]:
            answer = await client.request(method, path, headers=bearer(BOB))
            assert answer.status_code == 404, f"{method} {path}: {answer.status_code} {answer.text}"
            assert answer.json()["title"] == "Task not found"
        assert (await client.get("/v1/tasks", headers=bearer(BOB))).json() == {"tasks": []}
        mine = (await client.get("/v1/tasks", headers=bearer(ALICE))).json()["tasks"]
        assert [(t["id"], t["client"]) for t in mine] == [(task, "alice")]
        assert (await client.get(f"/v1/tasks/{task}", headers=bearer(ALICE))).json()["status"] == "running"
        cancelled = await client.delete(f"/v1/tasks/{task}", headers=bearer(ALICE))
        assert cancelled.status_code == 200 and cancelled.json()["status"] == "cancelled"
        assert (await secured.state.store.get_task(task)).client == "alice"  # bound in the store, across restarts


async def test_readyz_shows_no_database_path(settings):
    async with running_app(create_app(settings, services=lambda request: None)) as client:
        ready = await client.get("/readyz")
    assert ready.status_code == 200 and settings.db_path not in ready.text and "db_path" not in ready.json()


async def test_the_orchestrator_calls_a_sim_with_tokens_with_its_own(settings):
    sim_settings = SimSettings(tokens=SecretStr(f"orchestrator:{ORCH},alice:{ALICE}"))
    spec = SessionCreate.model_validate({"task": "stack_in_order", "seed": 3})
    with_token = settings.model_copy(update={"service_token": SecretStr(f"orchestrator:{ORCH}")})
    async with open_stack(with_token, apps={"sim": sim_app(sim_settings)}, include=["sim"]) as services:
        session = await services.sim.create_session(spec)
        assert (await session.step(0.05)).sim_time_s > 0
        await session.close()
    async with open_stack(settings, apps={"sim": sim_app(sim_settings)}, include=["sim"]) as services:
        with pytest.raises(ServiceCallError) as refused:
            await services.sim.create_session(spec)
    assert refused.value.status == 401


def test_a_service_token_of_two_entries_is_refused(settings):
    with pytest.raises(SettingsError, match="give one"):
        settings.model_copy(update={"service_token": SecretStr(f"a:{ALICE},b:{BOB}")}).service_bearer()
