"""``doremi plan --planner-url`` against a planner service that asks for tokens: the CLI sends
``DOREMI_TOKEN`` (or the file named by ``DOREMI_TOKEN_FILE``) as its bearer token."""

import argparse

import pytest

from services.common.auth import client_headers
from services.common.settings import SettingsError
from services.common.testing import serving_on_loopback
from services.planner.cli import register
from services.planner.config import PlannerSettings
from services.planner.main import create_app

TOKEN = "cli-user-0123456789abcdef"


@pytest.fixture(scope="module")
def planner_with_tokens():
    app = create_app(PlannerSettings(backend="symbolic", tokens=f"cli:{TOKEN}"))
    with serving_on_loopback(app) as url:
        yield url


def plan(url: str) -> int:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["plan", "--instruction", "Put the red block in the fixture", "--planner-url", url])
    return args.func(args)


def test_without_a_token_the_cli_exits_with_the_services_401(planner_with_tokens, monkeypatch, capsys):
    monkeypatch.delenv("DOREMI_TOKEN", raising=False)
    monkeypatch.delenv("DOREMI_TOKEN_FILE", raising=False)
    assert plan(planner_with_tokens) == 2
    assert "401" in capsys.readouterr().out


def test_the_token_of_doremi_token_is_sent(planner_with_tokens, monkeypatch, capsys):
    monkeypatch.setenv("DOREMI_TOKEN", TOKEN)
    assert plan(planner_with_tokens) == 0
    assert "Pick the red block" in capsys.readouterr().out


def test_the_token_can_come_from_a_file(planner_with_tokens, tmp_path, monkeypatch, capsys):
    secret = tmp_path / "token"
    secret.write_text(TOKEN + "\n")
    monkeypatch.delenv("DOREMI_TOKEN", raising=False)
    monkeypatch.setenv("DOREMI_TOKEN_FILE", str(secret))
    assert plan(planner_with_tokens) == 0


def test_client_headers_are_empty_without_a_token_and_refuse_both_ways_at_once(tmp_path):
    assert client_headers({}) == {}
    assert client_headers({"DOREMI_TOKEN": " t0ken "}) == {"Authorization": "Bearer t0ken"}
    with pytest.raises(SettingsError, match="DOREMI_TOKEN and DOREMI_TOKEN_FILE"):
        client_headers({"DOREMI_TOKEN": "a", "DOREMI_TOKEN_FILE": str(tmp_path / "x")})
    with pytest.raises(SettingsError, match="DOREMI_TOKEN_FILE"):
        client_headers({"DOREMI_TOKEN_FILE": str(tmp_path / "missing")})
