"""The ``openai`` backend against a real OpenAI-compatible server: ``transformers serve`` (the pinned
transformers) on 127.0.0.1, serving a tiny random model built offline. A random model answers junk,
so what is asserted is the contract: a usable plan, or the 502 problem "Upstream LLM reply unusable"
within the plan's budget, after at most the one corrected retry (the server's own count of the
completions it answered), never a retry of the short prompt's deterministic answer."""

import json
import time

import pytest

from services.common.testing import running_app
from services.planner.backends.openai.backend import PLAN_MARGIN_S
from services.planner.backends.openai.local_server import TransformersServe
from services.planner.config import PlannerSettings
from services.planner.main import create_app
from tests.planner.test_openai import ground_body, plan_body
from tests.planner.tiny_lm import build_tiny_lm

pytestmark = pytest.mark.slow

BUDGET_S = 30.0
CHAT_TEMPLATE = (
    "{% for m in messages %}{{ m['role'] }}: {{ m['content'] }}\n{% endfor %}{% if add_generation_prompt %}assistant:"
    "{% endif %}"
)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = build_tiny_lm(tmp_path_factory.mktemp("tiny-served-lm"))
    config_path = folder / "tokenizer_config.json"
    config = json.loads(config_path.read_text())
    config_path.write_text(json.dumps({**config, "chat_template": CHAT_TEMPLATE}))
    with TransformersServe(folder, threads=1) as running:
        yield running


def settings(server: TransformersServe, **overrides) -> PlannerSettings:
    return PlannerSettings(
        backend="openai",
        openai_base_url=server.base_url,
        openai_model=server.model,
        openai_timeout_s=BUDGET_S,
        openai_max_tokens=24,
        **overrides,
    )


async def plan_through(server: TransformersServe, d3_history, **overrides):
    before = server.completions()
    async with running_app(create_app(settings(server, **overrides))) as client:
        ready = await client.get("/readyz")
        start = time.perf_counter()
        r = await client.post("/v1/plan", json=plan_body(d3_history))
        elapsed = time.perf_counter() - start
    assert ready.status_code == 200 and ready.json()["endpoint_answers"] is True
    return r, elapsed, server.completions() - before


def assert_usable_or_unusable(r, elapsed: float) -> None:
    assert elapsed < BUDGET_S + PLAN_MARGIN_S, f"the plan took {elapsed:.1f} s, over its budget"
    if r.status_code == 200:
        body = r.json()
        assert body["step"] in [*plan_body()["admissible_skills"], "Done"]
        assert set(body["constraints"]) <= set(plan_body()["admissible_constraints"])
    else:
        assert r.status_code == 502, r.text
        assert r.headers["content-type"].startswith("application/problem+json")
        assert r.json()["title"] == "Upstream LLM reply unusable"


async def test_d2_chat_plan_through_transformers_serve_keeps_the_contract(server, d3_history):
    # transformers serve takes response_format and ignores it: the auto mode's free-text path
    r, elapsed, served = await plan_through(server, d3_history)
    assert_usable_or_unusable(r, elapsed)
    assert 1 <= served <= 2, "one completion, and at most the one corrected retry"
    if r.status_code == 502:
        assert r.json()["extensions"]["completions"] == served
    assert "Ignoring unsupported fields in the request: {'response_format'}" in server.log(20000)


async def test_short_prompt_plan_through_transformers_serve_is_never_retried(server, d3_history):
    r, elapsed, served = await plan_through(server, d3_history, openai_prompt="short")
    assert_usable_or_unusable(r, elapsed)
    assert served == 1, "the short prompt's answer at temperature 0 is deterministic: no retry"
    if r.status_code == 502:
        assert r.json()["extensions"]["completions"] == 1


async def test_ground_through_transformers_serve_is_checked_or_refused(server):
    before = server.completions()
    async with running_app(create_app(settings(server, openai_ground="model"))) as client:
        r = await client.post("/v1/ground", json=ground_body("Put the blue block in the fixture"))
    assert server.completions() - before == 1
    if r.status_code == 200:
        assert r.json()["grounded_by"] == "model"
        assert r.json()["instruction"] == "Pick the blue block and place it in the fixture"
    else:
        assert r.status_code in (422, 502), r.text
        assert r.json()["title"] in ("Instruction not grounded", "Upstream LLM reply unusable")
