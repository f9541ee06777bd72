"""The service kit's security: bearer tokens on /v1, trusted hosts, secrets from files, no internals
in public answers (docs/design.md "Security")."""

import logging

import httpx
import pytest
from fastapi import Request

from orchestrator.config import OrchestratorSettings
from services.common.app import build_app
from services.common.routes import service_router
from services.common.settings import ServiceSettings, SettingsError
from services.common.testing import running_app

ALICE = "alice-0123456789abcdef"
BOB = "bob-0123456789abcdef0"


def _app(**settings):
    router = service_router()

    @router.get("/crash")
    async def crash() -> None:
        raise RuntimeError("/secret/path/weights.bin is missing")

    @router.get("/client")
    async def client(request: Request) -> dict:
        return {"client": request.state.client}

    async def load(app):
        return {"backend": "fake"}

    return build_app("kit", ServiceSettings(**settings), routers=[router], load=load)


def bearer(token: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {token}"}


async def test_a_service_with_tokens_answers_401_without_or_with_a_wrong_one():
    async with running_app(_app(tokens=f"alice:{ALICE},bob:{BOB}")) as client:
        missing = await client.get("/v1/client")
        wrong = await client.get("/v1/client", headers=bearer("not-a-token-of-anyone"))
        basic = await client.get("/v1/client", headers={"Authorization": f"Basic {ALICE}"})
        alice = await client.get("/v1/client", headers=bearer(ALICE))
        bob = await client.get("/v1/client", headers=bearer(BOB))
        health = await client.get("/healthz")
    for refused in (missing, wrong, basic):
        assert refused.status_code == 401, refused.text
        assert refused.headers["content-type"] == "application/problem+json"
        assert refused.headers["www-authenticate"].startswith("Bearer")
        assert ALICE not in refused.text and BOB not in refused.text
    assert "no bearer token" in missing.json()["detail"]
    assert "not one this service accepts" in wrong.json()["detail"]
    assert alice.json() == {"client": "alice"} and bob.json() == {"client": "bob"}
    assert health.status_code == 200  # liveness stays open to the health checks


async def test_a_service_without_tokens_asks_for_none():
    async with running_app(_app()) as client:
        answer = await client.get("/v1/client")
    assert answer.status_code == 200 and answer.json() == {"client": None}


async def test_tokens_come_from_a_secret_file(tmp_path, monkeypatch):
    secret = tmp_path / "tokens"
    secret.write_text(f"# the clients\nalice:{ALICE}\n\nbob: {BOB}\n")
    monkeypatch.setenv("KIT_TOKENS_FILE", str(secret))

    class KitSettings(ServiceSettings):
        model_config = {**ServiceSettings.model_config, "env_prefix": "KIT_"}

    router = service_router()

    @router.get("/client")
    async def client(request: Request) -> dict:
        return {"client": request.state.client}

    async def load(app):
        return {}

    app = build_app("kit", KitSettings.from_env(), routers=[router], load=load)
    async with running_app(app) as http:
        assert (await http.get("/v1/client", headers=bearer(BOB))).json() == {"client": "bob"}
        assert (await http.get("/v1/client")).status_code == 401


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"tokens": "alice"}, "entry 1 is not 'client:token'"),
        ({"tokens": "alice:short"}, "shorter than 16"),
        ({"tokens": f"alice:{ALICE},alice:{BOB}"}, "listed twice"),
        ({"tokens": f"alice:{ALICE}", "tokens_file": "/nonexistent"}, "both set"),
        ({"tokens_file": "/nonexistent/tokens"}, "cannot read it"),
    ],
)
def test_bad_token_settings_stop_the_service_naming_the_variable(settings, message):
    with pytest.raises(SettingsError, match=message) as caught:
        _app(**settings)
    assert "TOKENS" in str(caught.value) and ALICE not in str(caught.value)


def test_the_orchestrator_refuses_to_listen_beyond_loopback_without_tokens(monkeypatch, tmp_path):
    monkeypatch.setenv("ORCH_HOST", "0.0.0.0")
    with pytest.raises(SettingsError) as caught:
        OrchestratorSettings.from_env()
    assert "ORCH_HOST" in str(caught.value) and "ORCH_TOKENS" in str(caught.value)
    for loopback in ("127.0.0.1", "::1", "localhost"):
        assert OrchestratorSettings(host=loopback).tokens is None
    secret = tmp_path / "tokens"
    secret.write_text(f"alice:{ALICE}\n")
    monkeypatch.setenv("ORCH_TOKENS_FILE", str(secret))
    assert OrchestratorSettings.from_env().host == "0.0.0.0"


async def test_only_trusted_hosts_are_served():
    app = _app(trusted_hosts="localhost,127.0.0.1,*.doremi.internal")
    async with running_app(app, base_url="http://127.0.0.1") as client:
        assert (await client.get("/healthz")).status_code == 200
        assert (await client.get("/healthz", headers={"Host": "sim.doremi.internal"})).status_code == 200
        rebound = await client.get("/v1/client", headers={"Host": "attacker.example"})
        empty = await client.get("/healthz", headers={"Host": ""})
    for refused, reason in ((rebound, "'attacker.example' is not among"), (empty, "missing or empty")):
        assert refused.status_code == 400 and refused.headers["content-type"] == "application/problem+json"
        problem = refused.json()
        assert problem["errors"][0]["field"] == "host" and reason in problem["errors"][0]["reason"]


async def test_a_crash_answers_500_without_the_exception_text(caplog):
    async with running_app(_app()) as client:
        transport = httpx.ASGITransport(app=client._transport.app, raise_app_exceptions=False)
        async with httpx.AsyncClient(transport=transport, base_url="http://testserver") as quiet:
            with caplog.at_level(logging.ERROR, logger="doremi.service"):
                crashed = await quiet.get("/v1/crash")
    assert crashed.status_code == 500
    assert crashed.headers["content-type"] == "application/problem+json"
    assert "secret" not in crashed.text and "RuntimeError" not in crashed.text
    assert "/secret/path/weights.bin" in caplog.text  # ... it went to the service's log instead


def test_an_unreadable_service_token_stops_the_orchestrator_naming_it(tmp_path):
    from orchestrator.main import create_app

    with pytest.raises(SettingsError, match="ORCH_SERVICE_TOKEN_FILE=.*cannot read it"):
        create_app(OrchestratorSettings(db_path=":memory:", service_token_file=str(tmp_path / "missing")))


def test_the_launcher_serves_only_loopback_names_on_loopback(monkeypatch):
    from doremi.launcher import _service_env

    monkeypatch.delenv("SIM_TRUSTED_HOSTS", raising=False)
    assert _service_env("sim", "127.0.0.1", {"sim": 8103}, None)["SIM_TRUSTED_HOSTS"] == "127.0.0.1,localhost"
    assert "SIM_TRUSTED_HOSTS" not in _service_env("sim", "0.0.0.0", {"sim": 8103}, None)
    monkeypatch.setenv("SIM_TRUSTED_HOSTS", "sim.lan")
    assert _service_env("sim", "127.0.0.1", {"sim": 8103}, None)["SIM_TRUSTED_HOSTS"] == "sim.lan"
