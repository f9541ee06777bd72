"""The openai backend against a fake OpenAI-compatible server (respx)."""

import json

import httpx
import pytest
import respx

from language.goals import parse_goal
from services.common.testing import running_app
from services.planner.backends.openai.replies import ReplyError, parse_reply
from services.planner.config import PlannerSettings
from services.planner.main import create_app
from services.planner.tasks import vocabulary
from tests.planner.conftest import D3_INSTRUCTION

BASE = "http://llm.test/v1"


def settings(**overrides) -> PlannerSettings:
    return PlannerSettings(
        backend="openai", openai_base_url=BASE, openai_model="fake-gpt", openai_api_key="sk-test", **overrides
    )


def plan_body(history=()) -> dict:
    skills, constraints = vocabulary(parse_goal(D3_INSTRUCTION))
    return {
        "instruction": D3_INSTRUCTION,
        "scene": "tabletop",
        "admissible_skills": skills,
        "admissible_constraints": constraints,
        "history": [h.model_dump() for h in history],
    }


def chat(content: str) -> httpx.Response:
    return httpx.Response(200, json={"choices": [{"index": 0, "message": {"role": "assistant", "content": content}}]})


class FakeLLM:
    """Answers chat completions from a script and keeps what it was asked."""

    def __init__(self, *replies) -> None:
        self.replies = list(replies)
        self.requests: list[dict] = []

    def __call__(self, request: httpx.Request) -> httpx.Response:
        self.requests.append(json.loads(request.content))
        reply = self.replies.pop(0)
        if isinstance(reply, Exception):
            raise reply
        return reply if isinstance(reply, httpx.Response) else chat(reply)


@pytest.fixture
def fake_llm():
    with respx.mock(assert_all_mocked=False) as router:
        yield router


async def test_happy_path_parses_step_and_constraints(fake_llm, d3_history):
    llm = FakeLLM("(5) Pick the red block, [Constraint: The robot is holding red block]")
    route = fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body(d3_history))
    assert r.status_code == 200, r.text
    data = r.json()
    assert data["step"] == "Pick the red block"
    assert data["constraints"] == ["The robot is holding red block"]
    assert data["backend"] == "openai" and data["model"] == "fake-gpt"
    sent = llm.requests[0]
    assert sent["temperature"] == 0 and sent["model"] == "fake-gpt"
    assert sent["messages"][1]["content"].endswith("[Detector: the red block is not on the brown block], (5)")
    assert route.calls[0].request.headers["authorization"] == "Bearer sk-test"


async def test_malformed_reply_is_retried_once_with_the_error(fake_llm):
    llm = FakeLLM("I would juggle the blocks.", "Pick the red block, [Constraint: The robot is holding red block]")
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 200 and r.json()["step"] == "Pick the red block"
    retry = llm.requests[1]["messages"]
    assert retry[-2] == {"role": "assistant", "content": "I would juggle the blocks."}
    assert "is not one of the admissible skills" in retry[-1]["content"]


async def test_twice_malformed_reply_is_a_502_problem(fake_llm):
    fake_llm.post(f"{BASE}/chat/completions").mock(
        side_effect=FakeLLM("Juggle.", "Pick the purple block, [Constraint:]")
    )
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 502
    assert r.headers["content-type"].startswith("application/problem+json")
    problem = r.json()
    assert problem["title"] == "Upstream LLM reply unusable" and "purple block" in problem["detail"]


async def test_timeout_is_a_504_problem(fake_llm):
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=httpx.ReadTimeout("slow"))
    async with running_app(create_app(settings(openai_timeout_s=0.5))) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 504 and "0.5 s" in r.json()["detail"]


async def test_upstream_500_is_a_502_problem_with_its_status(fake_llm):
    fake_llm.post(f"{BASE}/chat/completions").mock(return_value=httpx.Response(500, text="overloaded"))
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 502
    assert "500" in r.json()["detail"] and r.json()["extensions"]["upstream_status"] == 500


async def test_reply_without_choices_is_a_502_problem(fake_llm):
    fake_llm.post(f"{BASE}/chat/completions").mock(return_value=httpx.Response(200, json={"error": "nope"}))
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 502 and "choices" in r.json()["detail"]


async def test_full_plan_through_the_chat_endpoint(fake_llm):
    llm = FakeLLM(
        "Pick the red block, [Constraint: The robot is holding red block]",
        "Place the red block on the brown block, [Constraint: The red block is on the brown block]",
        "Done.",
    )
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings())) as client:
        body = {k: v for k, v in plan_body().items() if k != "history"}
        r = await client.post("/v1/plan/full", json=body)
    assert [s["step"] for s in r.json()["steps"]] == [
        "Pick the red block",
        "Place the red block on the brown block",
        "Done",
    ]


def test_parse_reply_grounds_loose_phrasing():
    skills, constraints = vocabulary(parse_goal(D3_INSTRUCTION))
    step, cons = parse_reply(
        "place red block on brown block, [Constraint: red block on brown block]\nbecause...", skills, constraints
    )
    assert step == "Place the red block on the brown block"
    assert cons == ["The red block is on the brown block"]
    assert parse_reply("Done.", skills, constraints) == ("Done", [])


def test_parse_reply_refuses_an_inadmissible_constraint():
    skills, constraints = vocabulary(parse_goal(D3_INSTRUCTION))
    with pytest.raises(ReplyError, match="not one of the admissible constraints"):
        parse_reply("Pick the red block, [Constraint: The robot is holding purple block]", skills, constraints)
    with pytest.raises(ReplyError, match="cannot parse constraint"):
        parse_reply("Pick the red block, [Constraint: the moon is full]", skills, constraints)


async def test_active_set_is_the_shared_bookkeeping_after_a_mid_skill_violation(fake_llm, d3_history):
    from schemas.planner import Feedback, PlanRequest
    from services.planner.backends.symbolic import SymbolicPlanner

    history = [
        *d3_history[:3],
        d3_history[3].model_copy(
            update={"feedback": [Feedback(kind="violation", text="the red block is not on the brown block")]}
        ),
    ]
    llm = FakeLLM("(5) Place the green block on the table, [Constraint:]")
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body(history))
    assert r.status_code == 200, r.text
    symbolic = await SymbolicPlanner(PlannerSettings(backend="symbolic")).plan(
        PlanRequest.model_validate(plan_body(history))
    )
    # the place was stopped mid-skill: the green block is still held and still monitored
    assert r.json()["active_constraints"] == symbolic.active_constraints == ["The robot is holding green block"]
    assert r.json()["removed"] == ["The robot is holding green block"]


@pytest.fixture
def models_endpoint():
    """A real OpenAI-compatible stub on loopback that answers ``GET /v1/models``."""
    from fastapi import FastAPI

    from services.common.testing import serving_on_loopback

    app = FastAPI()

    @app.get("/v1/models")
    async def models() -> dict:
        return {"object": "list", "data": [{"id": "fake-gpt", "object": "model"}]}

    with serving_on_loopback(app) as url:
        yield f"{url}/v1"


async def test_readyz_checks_that_the_endpoint_answers(models_endpoint):
    app = create_app(PlannerSettings(backend="openai", openai_base_url=models_endpoint))
    async with running_app(app) as client:
        ready = await client.get("/readyz")
    assert ready.status_code == 200
    assert ready.json()["endpoint"] == models_endpoint and ready.json()["endpoint_answers"] is True
    assert ready.json()["plan_timeout_s"] == 30.0 + 5.0, "one budget per plan, completions included, plus a margin"


async def test_readyz_without_an_endpoint_is_503_saying_so():
    from doremi.launcher import free_port

    base = f"http://127.0.0.1:{free_port()}/v1"  # nothing listens there
    app = create_app(PlannerSettings(backend="openai", openai_base_url=base))
    async with running_app(app) as client:
        ready = await client.get("/readyz")
    assert ready.status_code == 503 and ready.headers["content-type"] == "application/problem+json"
    assert f"the openai endpoint does not answer: GET {base}/models" in ready.json()["detail"]
    assert ready.json()["extensions"] == {"load_failed": False}, "the endpoint may come up later"


@pytest.mark.parametrize(
    "reply",
    [
        "1. Pick the red block",
        '"Pick the red block."',
        "Step: Pick the red block.",
        "Next step: Pick the red block, [Constraint: The robot is holding red block].",
        "**Pick the red block**",
        "- Pick the red block",
        "Sure! Here is the next step:\n(5) Pick the red block, [Constraint: The robot is holding red block]",
        "Step 5: \u201cPick the red block\u201d",
    ],
)
def test_parse_reply_reads_the_usual_shapes_of_a_chat_reply(reply):
    skills, constraints = vocabulary(parse_goal(D3_INSTRUCTION))
    step, written = parse_reply(reply, skills, constraints)
    assert step == "Pick the red block"
    assert written in ([], ["The robot is holding red block"])


async def test_a_retry_that_repeats_the_unusable_reply_is_a_502_saying_so(fake_llm):
    llm = FakeLLM("Juggle the blocks.", "Juggle the blocks.")
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 502 and len(llm.requests) == 2
    assert "repeated its unusable reply" in r.json()["detail"]


async def test_no_retry_once_the_plans_budget_is_spent(fake_llm):
    llm = FakeLLM("Juggle the blocks.", "Pick the red block")
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings(openai_timeout_s=0.5))) as client:
        r = await client.post("/v1/plan", json=plan_body())
        ready = (await client.get("/readyz")).json()
    assert r.status_code == 502 and len(llm.requests) == 1, "a retry would overrun the plan's budget"
    assert "budget is spent" in r.json()["detail"]
    assert ready["plan_timeout_s"] == 0.5 + 5.0


def completion(text: str) -> httpx.Response:
    return httpx.Response(200, json={"choices": [{"index": 0, "text": text, "finish_reason": "stop"}]})


async def test_a_json_schema_of_the_admissible_sets_is_sent_and_its_json_reply_read(fake_llm):
    llm = FakeLLM('{"step": "Pick the red block", "constraints": ["The robot is holding red block"]}')
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 200, r.text
    assert r.json()["step"] == "Pick the red block" and r.json()["constraints"] == ["The robot is holding red block"]
    sent = llm.requests[0]["response_format"]
    assert sent["type"] == "json_schema" and sent["json_schema"]["strict"] is True
    schema = sent["json_schema"]["schema"]
    skills, constraints = vocabulary(parse_goal(D3_INSTRUCTION))
    assert schema["properties"]["step"]["enum"] == [*skills, "Done"]
    assert schema["properties"]["constraints"]["items"]["enum"] == constraints
    assert schema["required"] == ["step", "constraints"] and schema["additionalProperties"] is False


async def test_a_json_reply_outside_the_admissible_sets_is_refused(fake_llm):
    fake_llm.post(f"{BASE}/chat/completions").mock(
        side_effect=FakeLLM(
            '{"step": "Juggle", "constraints": []}',
            '{"step": "Pick the red block", "constraints": ["The robot is holding purple block"]}',
        )
    )
    async with running_app(create_app(settings())) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 502 and r.json()["title"] == "Upstream LLM reply unusable"
    assert "'Juggle' is not one of the admissible skills" in r.json()["detail"]
    assert "purple block" in r.json()["detail"] and r.json()["extensions"]["completions"] == 2


async def test_auto_falls_back_to_free_text_when_the_server_refuses_the_schema(fake_llm):
    refusal = httpx.Response(422, json={"detail": "Unexpected fields in the request: {'response_format'}"})
    llm = FakeLLM(refusal, "Pick the red block", "Place the red block on the brown block")
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings())) as client:
        first = await client.post("/v1/plan", json=plan_body())
        second = await client.post("/v1/plan", json=plan_body())
    assert first.status_code == 200 and first.json()["step"] == "Pick the red block"
    assert second.status_code == 200 and second.json()["step"] == "Place the red block on the brown block"
    assert ["response_format" in sent for sent in llm.requests] == [True, False, False], "refused once, then free text"


async def test_json_schema_mode_says_so_when_the_server_refuses_it(fake_llm):
    llm = FakeLLM(httpx.Response(400, json={"error": "unknown field response_format"}))
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings(openai_structured="json_schema"))) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 502 and len(llm.requests) == 1
    assert "PLANNER_OPENAI_STRUCTURED=json_schema" in r.json()["detail"]
    assert r.json()["extensions"]["upstream_status"] == 400


async def test_none_mode_sends_no_schema(fake_llm):
    llm = FakeLLM("Pick the red block")
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings(openai_structured="none"))) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 200 and "response_format" not in llm.requests[0]


async def test_the_short_prompt_is_the_fine_tuned_planners_as_a_text_completion(fake_llm, d3_history):
    from schemas.planner import PlanRequest
    from services.planner.backends.hf.names import Names
    from services.planner.backends.hf.short_prompt import prompt_text

    request = PlanRequest.model_validate(plan_body(d3_history))
    names = Names.of_request(request)  # the fine-tuned model reads and writes slots, not names
    llm = FakeLLM(completion(names.hide(" Pick the red block [The robot is holding red block]")))
    route = fake_llm.post(f"{BASE}/completions").mock(side_effect=llm)
    async with running_app(create_app(settings(openai_prompt="short"))) as client:
        r = await client.post("/v1/plan", json=plan_body(d3_history))
    assert r.status_code == 200, r.text
    assert r.json()["step"] == "Pick the red block" and r.json()["constraints"] == ["The robot is holding red block"]
    sent = llm.requests[0]
    assert "red" not in sent["prompt"] and sent["prompt"] == prompt_text(names.hide_request(request))
    assert sent["prompt"].endswith("\nNext:") and sent["stop"] == ["\n", "]"] and sent["temperature"] == 0
    assert route.call_count == 1


async def test_an_unusable_short_answer_is_a_502_without_a_retry(fake_llm):
    llm = FakeLLM(completion(" Juggle the blocks [The robot is holding red block]"))
    fake_llm.post(f"{BASE}/completions").mock(side_effect=llm)
    async with running_app(create_app(settings(openai_prompt="short"))) as client:
        r = await client.post("/v1/plan", json=plan_body())
    assert r.status_code == 502 and len(llm.requests) == 1, "the same prompt at temperature 0 gives the same answer"
    assert r.json()["extensions"]["completions"] == 1 and "'Juggle the blocks'" in r.json()["detail"]


@pytest.mark.parametrize(
    ("reply", "expected"),
    [
        (" Done", ("Done", [])),
        (" Pick the red block []", ("Pick the red block", [])),
        # cut by the "]" stop sequence, or written on past the list by a model served without it
        (
            " Pick the red block [The robot is holding red block",
            ("Pick the red block", ["The robot is holding red block"]),
        ),
        (
            " Pick the red block [ The robot is holding red block] red block] is on the [ The",
            ("Pick the red block", ["The robot is holding red block"]),
        ),
        (
            " Place the red block on the brown block [The red block is on the brown block, The robot is not holding"
            " red block]\n(6) Pick",
            (
                "Place the red block on the brown block",
                ["The red block is on the brown block", "The robot is not holding red block"],
            ),
        ),
    ],
)
def test_parse_short_answer(reply, expected):
    from services.planner.backends.openai.replies import parse_short_answer

    skills, constraints = vocabulary(parse_goal(D3_INSTRUCTION))
    assert parse_short_answer(reply, skills, constraints) == expected


def ground_body(instruction: str, task: str | None = "pick_place") -> dict:
    from language.scenes import scene_vocabulary

    tabletop = scene_vocabulary("tabletop")
    return {
        "instruction": instruction,
        "scene": "tabletop",
        "task": task,
        "objects": list(tabletop.objects),
        "places": list(tabletop.places),
    }


async def test_ground_asks_the_model_to_choose_among_the_candidates(fake_llm):
    llm = FakeLLM('{"instruction": "Pick the blue block and place it in the fixture"}')
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=llm)
    async with running_app(create_app(settings(openai_ground="model"))) as client:
        r = await client.post("/v1/ground", json=ground_body("Could you drop the blue one into the fixture?"))
    assert r.status_code == 200, r.text
    assert r.json()["grounded_by"] == "model" and r.json()["backend"] == "openai"
    assert r.json()["instruction"] == "Pick the blue block and place it in the fixture"
    schema = llm.requests[0]["response_format"]["json_schema"]["schema"]
    assert schema["properties"]["instruction"]["enum"] == ["Pick the blue block and place it in the fixture"]


async def test_ground_through_the_model_obeys_the_shared_mention_check(fake_llm):
    fake_llm.post(f"{BASE}/chat/completions").mock(
        side_effect=FakeLLM("Pick the red block and place it in the fixture.")
    )
    async with running_app(create_app(settings(openai_ground="model"))) as client:
        r = await client.post("/v1/ground", json=ground_body("Put the blue block in the fixture"))
    assert r.status_code == 422 and r.json()["title"] == "Instruction not grounded"
    assert "names the blue block, which the goal" in r.json()["errors"][0]["reason"]


async def test_a_grounding_reply_that_names_no_goal_is_a_502(fake_llm):
    fake_llm.post(f"{BASE}/chat/completions").mock(side_effect=FakeLLM("I like blue."))
    async with running_app(create_app(settings(openai_ground="model"))) as client:
        r = await client.post("/v1/ground", json=ground_body("Put the blue block in the fixture"))
    assert r.status_code == 502 and r.json()["title"] == "Upstream LLM reply unusable"
    assert "names no goal" in r.json()["detail"]


async def test_ground_by_the_rules_asks_no_model_by_default():
    with respx.mock(assert_all_mocked=False, assert_all_called=False) as router:
        route = router.post(f"{BASE}/chat/completions").mock(side_effect=FakeLLM())
        async with running_app(create_app(settings())) as client:
            r = await client.post("/v1/ground", json=ground_body("Put the blue block in the fixture"))
    assert r.status_code == 200 and r.json()["grounded_by"] == "rules" and route.call_count == 0


async def test_ground_with_the_short_prompt_reads_the_fine_tuned_planners_goal_line(fake_llm):
    llm = FakeLLM(completion(" Pick the o1 block and place it in the fixture"))  # o1: the first colour named
    fake_llm.post(f"{BASE}/completions").mock(side_effect=llm)
    async with running_app(create_app(settings(openai_prompt="short", openai_ground="model"))) as client:
        r = await client.post("/v1/ground", json=ground_body("Could you drop the blue one into the fixture?"))
    assert r.status_code == 200, r.text
    assert r.json()["grounded_by"] == "model"
    assert r.json()["instruction"] == "Pick the blue block and place it in the fixture"
    assert llm.requests[0]["prompt"] == "Instruction: could you drop the o1 one into the fixture?\nGoal:"
