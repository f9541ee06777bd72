"""docker-compose.yml validates with the compose v2 binary and agrees with the settings classes."""

import importlib
import json
import os
import shlex
import subprocess
from pathlib import Path

import compose as compose_pkg
import pytest
from pydantic_settings import BaseSettings

from doremi.services import SERVICES
from services.common.auth import credentials_of

ROOT = Path(__file__).resolve().parents[2]
COMPOSE_FILE = ROOT / "docker-compose.yml"
# The PyPI wrapper script always exits 0; the binary inside the package tells the truth.
COMPOSE_BIN = Path(compose_pkg.__file__).parent / "docker-compose"
CONFIG_MODULES = {
    "planner": "services.planner.config",
    "detector": "services.detector.config",
    "sim": "services.sim.config",
    "orchestrator": "orchestrator.config",
}


def _compose(*args: str, file: Path = COMPOSE_FILE) -> subprocess.CompletedProcess:
    """The compose binary on the file as a user's shell reads it: without the service variables
    this suite sets for itself (tests/conftest.py pins PLANNER_BACKEND)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PLANNER_", "DETECTOR_", "SIM_", "ORCH_"))}
    return subprocess.run(
        [str(COMPOSE_BIN), "-f", str(file), *args], capture_output=True, text=True, timeout=60, cwd=ROOT, env=env
    )


@pytest.fixture(scope="module")
def config() -> dict:
    result = _compose("config", "--format", "json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def _settings_class(service: str) -> type[BaseSettings]:
    module = importlib.import_module(CONFIG_MODULES[service])
    classes = [
        obj
        for obj in vars(module).values()
        if isinstance(obj, type) and issubclass(obj, BaseSettings) and obj.__module__ == module.__name__
    ]
    assert len(classes) == 1, f"{module.__name__} should define exactly one Settings class"
    return classes[0]


def test_compose_file_is_valid():
    result = _compose("config", "--quiet")
    assert result.returncode == 0, result.stderr


def test_the_validator_rejects_a_broken_file(tmp_path):
    broken = tmp_path / "docker-compose.yml"
    broken.write_text(
        "services:\n  planner:\n    image: x\n    depends_on:\n      ghost:\n        condition: service_healthy\n"
    )
    result = _compose("config", "--quiet", file=broken)
    assert result.returncode != 0
    assert "ghost" in result.stderr


# Replicas of a stateless service: the service's definition, under another name, without a published port.
REPLICAS = {"detector-2": "detector"}


def test_the_same_four_services_as_the_launcher_and_detector_replicas(config):
    assert set(config["services"]) == set(SERVICES) | set(REPLICAS)
    for replica, service in REPLICAS.items():
        spec, original = config["services"][replica], config["services"][service]
        assert spec["command"] == original["command"]
        # the same settings, but for the host name it is called by (trusted hosts)
        trusted = next(k for k in original["environment"] if k.endswith("TRUSTED_HOSTS"))
        assert {k: v for k, v in spec["environment"].items() if k != trusted} == {
            k: v for k, v in original["environment"].items() if k != trusted
        }
        assert not spec.get("ports"), "a replica is reached by the orchestrator, not from the host"
        assert spec["healthcheck"]["test"] == original["healthcheck"]["test"]


@pytest.mark.parametrize("service", sorted(SERVICES))
def test_command_port_and_env_agree_with_settings(config, service):
    spec = SERVICES[service]
    svc = config["services"][service]
    command = svc["command"] if isinstance(svc["command"], list) else shlex.split(svc["command"])
    assert command == ["python", "-m", "services.common.serve", spec.factory], "the launcher's runner"
    env = svc["environment"]
    port = int(env[f"{spec.env_prefix}PORT"])
    assert port == spec.default_port and env[f"{spec.env_prefix}HOST"] == "0.0.0.0"

    settings_cls = _settings_class(service)
    fields = settings_cls.model_fields
    assert fields["port"].default == spec.default_port
    assert settings_cls.model_config["env_prefix"] == spec.env_prefix

    published = {(p.get("host_ip"), int(p["target"])) for p in svc.get("ports", [])}
    # only the orchestrator is reachable from outside, and by default from this host alone
    assert published == ({("127.0.0.1", port)} if service == "orchestrator" else set())
    for name, _value in env.items():
        if name == "MUJOCO_GL":
            continue
        assert name.startswith(spec.env_prefix), f"{service}: {name} lacks the {spec.env_prefix} prefix"
        field = name.removeprefix(spec.env_prefix).lower()
        assert field in fields, f"{service}: {name} is no field of {settings_cls.__name__}"
    # The values the file passes must be ones the settings accept.
    settings_cls(
        **{
            name.removeprefix(spec.env_prefix).lower(): value
            for name, value in env.items()
            if name.startswith(spec.env_prefix)
        }
    )


@pytest.mark.parametrize("service", ["planner", "detector"])
def test_backend_default_matches_settings(config, service):
    spec = SERVICES[service]
    env = config["services"][service]["environment"]
    assert env[f"{spec.env_prefix}BACKEND"] == _settings_class(service).model_fields["backend"].default


def test_orchestrator_waits_for_healthy_services_and_keeps_its_database(config):
    orch = config["services"]["orchestrator"]
    assert {name: dep["condition"] for name, dep in orch["depends_on"].items()} == {
        "planner": "service_healthy",
        "detector": "service_healthy",
        "detector-2": "service_healthy",
        "sim": "service_healthy",
    }
    for name in ("planner", "detector", "sim"):
        assert config["services"][name]["healthcheck"]["test"]
        replicas = [name, *(r for r, s in REPLICAS.items() if s == name)]
        urls = ",".join(f"http://{r}:{SERVICES[name].default_port}" for r in replicas)
        assert orch["environment"][f"ORCH_{name.upper()}_URL"] == urls
    db_dir = str(Path(orch["environment"]["ORCH_DB_PATH"]).parent)
    assert any(v["type"] == "volume" and v["target"] == db_dir for v in orch["volumes"])


def test_only_the_orchestrator_leaves_the_internal_network_and_every_service_asks_for_tokens(config):
    assert config["networks"]["internal"]["internal"] is True
    for name, svc in config["services"].items():
        prefix = SERVICES[REPLICAS.get(name, name)].env_prefix
        env = svc["environment"]
        assert set(svc["networks"]) == ({"internal", "public"} if name == "orchestrator" else {"internal"})
        secret = "orchestrator_tokens" if name == "orchestrator" else "service_tokens"
        assert env[f"{prefix}TOKENS_FILE"] == f"/run/secrets/{secret}"
        assert secret in {s["source"] for s in svc["secrets"]}
        assert "127.0.0.1" in env[f"{prefix}TRUSTED_HOSTS"].split(",")  # the health check's host
        if name != "orchestrator":  # the host name the orchestrator calls it by
            assert name in env[f"{prefix}TRUSTED_HOSTS"].split(","), (name, env[f"{prefix}TRUSTED_HOSTS"])
    assert config["services"]["orchestrator"]["environment"]["ORCH_SERVICE_TOKEN_FILE"] == "/run/secrets/service_tokens"
    assert set(config["secrets"]) == {"orchestrator_tokens", "service_tokens"}


def test_make_secrets_writes_tokens_the_settings_accept(tmp_path):
    root = tmp_path / "repo"
    (root / "scripts").mkdir(parents=True)
    script = root / "scripts" / "make-secrets.sh"
    script.write_text((ROOT / "scripts" / "make-secrets.sh").read_text())
    result = subprocess.run(["bash", str(script)], capture_output=True, text=True, timeout=30)
    assert result.returncode == 0, result.stderr
    orchestrator = (root / "secrets" / "orchestrator_tokens").read_text()
    service = (root / "secrets" / "service_tokens").read_text()
    assert orchestrator.split(":", 1)[1].strip() in result.stdout
    assert (root / "secrets" / "service_tokens").stat().st_mode & 0o077 == 0
    clients = credentials_of(_settings_class("sim")(tokens_file=str(root / "secrets" / "service_tokens")))
    assert clients.client(service.split(":", 1)[1].strip()) == "orchestrator"
    orch = _settings_class("orchestrator")(
        host="0.0.0.0",
        tokens_file=str(root / "secrets" / "orchestrator_tokens"),
        service_token_file=str(root / "secrets" / "service_tokens"),
    )
    assert orch.service_bearer() == service.split(":", 1)[1].strip()
    assert credentials_of(orch).client(orchestrator.split(":", 1)[1].strip()) == "operator"
