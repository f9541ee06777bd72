"""Schemathesis against every service's OpenAPI document, on the four real services (loopback
processes, with tokens): generated valid and invalid requests for every operation, and every
answer checked — no 5xx, and the status code, content type, headers and body the document
names (its contract checks), invalid data refused, a missing token refused where one is asked.

Bounded: ``EXAMPLES`` generated requests per service (a few hundred, spread over its operations),
derandomized (the same requests each run), the coverage phase off (it alone sends thousands)."""

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis import strategies as st
from schemathesis.config import SchemathesisConfig
from schemathesis.generation.modes import GenerationMode

from doremi.launcher import ServiceGroup

pytestmark = pytest.mark.slow

TOKEN = "fuzzer-0123456789abcdef"
SERVICE_TOKEN = "orchestrator-0123456789abcdef"
EXAMPLES = {"planner": 250, "detector": 250, "sim": 300, "orchestrator": 250}
AUTH = {"Authorization": f"Bearer {TOKEN}"}
SESSION = {"task": "stack_in_order", "params": {"blocks": ["blue", "red", "green"]}, "seed": 3}
TASK = {
    "task": "stack_in_order",
    "instruction": "Stack blocks in the order of blue, red, and green",
    "clock": "realtime",
    "record_video": True,
}
CHECKS = [
    "not_a_server_error",
    "status_code_conformance",
    "content_type_conformance",
    "response_headers_conformance",
    "response_schema_conformance",
    "negative_data_rejection",
    "ignored_auth",
]
CONFIG = """
[phases.coverage]
enabled = false
[phases.stateful]
enabled = false
[checks]
enabled = false
{checks}
"""


@pytest.fixture(scope="module", autouse=True)
def subnormal_floats():
    """Hypothesis generates subnormal floats, which a process-wide flush-to-zero forbids; the hf
    planner sets one for its speed (``torch.set_flush_denormal``) in whatever process loads it, so
    a test session that ran the planner tests first must have it undone here."""
    import sys

    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_flush_denormal(False)
    yield


@pytest.fixture(scope="module")
def services(tmp_path_factory):
    tokens = f"fuzzer:{TOKEN},orchestrator:{SERVICE_TOKEN}"
    env = {
        "planner": {"PLANNER_TOKENS": tokens},
        "detector": {"DETECTOR_TOKENS": tokens},
        "sim": {"SIM_TOKENS": tokens, "SIM_MAX_SESSIONS": "8", "SIM_SESSION_LEASE_S": "30"},
        "orchestrator": {
            "ORCH_TOKENS": f"fuzzer:{TOKEN}",
            "ORCH_SERVICE_TOKEN": f"orchestrator:{SERVICE_TOKEN}",
            "ORCH_DB_PATH": str(tmp_path_factory.mktemp("orchestrator") / "tasks.sqlite3"),
            "ORCH_VIDEO_DIR": str(tmp_path_factory.mktemp("videos")),
            "ORCH_MAX_QUEUED_TASKS": "4",
        },
    }
    names = ["planner", "detector", "sim", "orchestrator"]
    with ServiceGroup(names, log_dir=tmp_path_factory.mktemp("logs"), ready_timeout_s=180, extra_env=env) as group:
        yield group.urls


def _schema(url: str):
    checks = "\n".join(f"{name}.enabled = true" for name in CHECKS)
    config = SchemathesisConfig.from_str(CONFIG.format(checks=checks))
    return schemathesis.openapi.from_url(f"{url}/openapi.json", config=config)


def _run(url: str, service: str, ids: dict[str, str] | None = None) -> None:
    """``EXAMPLES[service]`` requests, valid and invalid, spread over every operation of the document;
    with ``ids``, a third of them are valid requests naming those (a live session, a running task)."""
    schema = _schema(url)
    strategies = [schema.as_strategy(GenerationMode.POSITIVE), schema.as_strategy(GenerationMode.NEGATIVE)]
    if ids:
        strategies.append(schema.as_strategy(GenerationMode.POSITIVE, path_parameters=ids))
    cases = st.one_of(strategies)
    sent = []

    @given(case=cases)
    @settings(
        max_examples=EXAMPLES[service],
        deadline=None,
        derandomize=True,
        suppress_health_check=list(HealthCheck),
        database=None,
        phases=[Phase.generate, Phase.shrink],
    )
    def run(case):
        sent.append(f"{case.method} {case.path}")
        case.call_and_validate(headers=AUTH, timeout=30)

    run()
    operations = {f"{op.ok().method.upper()} {op.ok().path}" for op in schema.get_all_operations()}
    assert {call for call in sent} >= operations, f"operations never called: {operations - set(sent)}"


def _live_ids(urls: dict[str, str], service: str) -> dict[str, str]:
    """Ids that name something of the fuzzer's: an open sim session, a running (realtime) task."""
    if service == "sim":
        opened = httpx.post(f"{urls['sim']}/v1/sessions", json=SESSION, headers=AUTH, timeout=30)
        assert opened.status_code == 201, opened.text
        return {"session_id": opened.json()["session_id"]}
    if service == "orchestrator":
        accepted = httpx.post(f"{urls['orchestrator']}/v1/tasks", json=TASK, headers=AUTH, timeout=30)
        assert accepted.status_code == 202, accepted.text
        return {"task_id": accepted.json()["id"]}
    return {}


@pytest.mark.parametrize("service", list(EXAMPLES))
def test_no_server_error_and_no_contract_violation(services, service):
    _run(services[service], service, _live_ids(services, service))
