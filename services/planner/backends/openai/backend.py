"""``openai``: any OpenAI-compatible ``/v1/chat/completions`` endpoint (GPT-4 as in paper 4.1,
vLLM, llama.cpp, Ollama) at temperature 0; the reply is parsed and validated against the
admissible skills and constraints, retried once with the error appended, else a 502 problem.

One budget per plan: ``PLANNER_OPENAI_TIMEOUT_S`` bounds the whole plan, its completions
included (the retry gets what is left), and the backend advertises it plus a margin as its
``plan_timeout_s`` on ``/readyz``, which the orchestrator's plan timeout defaults to: the
backend's budget always fits inside the orchestrator's. A 502 is a deterministic failure (at
temperature 0 the same request gets the same reply), which the orchestrator never retries; a
retry that gets the very reply it corrected says so in the problem."""

import asyncio
import time

import httpx

from schemas.planner import PlanRequest, PlanResponse
from services.common.errors import ServiceError
from services.planner.backends.base import PlannerBackend
from services.planner.backends.openai.replies import ReplyError, parse_reply
from services.planner.config import PlannerSettings
from services.planner.prompt import few_shot, header, render_task
from services.planner.responses import plan_response

PLAN_MARGIN_S = 5.0
"""What ``plan_timeout_s`` adds to the plan's budget: the prompt, the parsing and the answer."""
MIN_RETRY_S = 1.0
"""The least budget left worth a retry; with less, the first reply's error is the answer."""

ANSWER_FORMAT = (
    "Answer with one line: the next step, written exactly as one of the admissible skills (or Done), "
    "then its constraints, e.g. 'Pick the red block, [Constraint: The robot is holding red block]'."
)


def system_message(request: PlanRequest) -> str:
    lines = [header(), ANSWER_FORMAT, "Admissible skills: " + "; ".join([*request.admissible_skills, "Done"])]
    if request.admissible_constraints:
        lines.append("Admissible constraints: " + "; ".join(request.admissible_constraints))
    return "\n".join(lines)


def user_message(request: PlanRequest) -> str:
    return f"{few_shot(request.scene)}\n\n{render_task(request.instruction, request.history)}"


def _unusable(detail: str, reply: str) -> ServiceError:
    return ServiceError(
        502,
        "Upstream LLM reply unusable",
        f"{detail} (last reply: {reply[:200]!r})",
        extensions={"reply": reply[:500]},
    )


class OpenAIPlanner(PlannerBackend):
    name = "openai"

    def __init__(self, settings: PlannerSettings) -> None:
        self.settings = settings
        self.model_id = settings.openai_model
        # one budget for the plan, both completions included (module docstring)
        self.plan_timeout_s = settings.openai_timeout_s + PLAN_MARGIN_S
        headers = {}
        if settings.openai_api_key is not None:
            headers["Authorization"] = f"Bearer {settings.openai_api_key.get_secret_value()}"
        self._client = httpx.AsyncClient(
            base_url=settings.openai_base_url, headers=headers, timeout=settings.openai_timeout_s
        )

    async def _complete(self, messages: list[dict], deadline: float) -> str:
        """One completion within what is left of the plan's budget (``deadline``, loop time)."""
        body = {
            "model": self.settings.openai_model,
            "messages": messages,
            "temperature": 0,
            "max_tokens": self.settings.openai_max_tokens,
        }
        where = f"{self.settings.openai_base_url}/chat/completions"
        budget = self.settings.openai_timeout_s
        left = deadline - asyncio.get_running_loop().time()
        try:
            async with asyncio.timeout(max(0.0, left)):
                response = await self._client.post("/chat/completions", json=body, timeout=max(0.001, left))
        except (httpx.TimeoutException, TimeoutError) as exc:
            raise ServiceError(
                504,
                "Upstream LLM timed out",
                f"{where} gave no answer within the plan's budget of {budget:g} s (PLANNER_OPENAI_TIMEOUT_S)",
            ) from exc
        except httpx.HTTPError as exc:
            raise ServiceError(502, "Upstream LLM unreachable", f"{where}: {type(exc).__name__}: {exc}") from exc
        if response.status_code != 200:
            raise ServiceError(
                502,
                "Upstream LLM error",
                f"{where} answered {response.status_code}: {response.text[:300]}",
                extensions={"upstream_status": response.status_code},
            )
        try:
            content = response.json()["choices"][0]["message"]["content"]
        except (ValueError, KeyError, IndexError, TypeError) as exc:
            raise ServiceError(
                502, "Upstream LLM error", f"{where} answered without choices[0].message.content"
            ) from exc
        if not isinstance(content, str):
            raise ServiceError(502, "Upstream LLM error", f"{where} answered a non-text message content")
        return content

    async def plan(self, request: PlanRequest) -> PlanResponse:
        start = time.perf_counter()
        deadline = asyncio.get_running_loop().time() + self.settings.openai_timeout_s
        messages = [
            {"role": "system", "content": system_message(request)},
            {"role": "user", "content": user_message(request)},
        ]
        reply = await self._complete(messages, deadline)
        try:
            step, constraints = parse_reply(reply, request.admissible_skills, request.admissible_constraints)
        except ReplyError as first:
            if deadline - asyncio.get_running_loop().time() < MIN_RETRY_S:
                raise _unusable(f"the reply did not parse: {first}, and the plan's budget is spent", reply) from first
            messages += [
                {"role": "assistant", "content": reply},
                {"role": "user", "content": f"That answer cannot be used: {first}. {ANSWER_FORMAT}"},
            ]
            retried = await self._complete(messages, deadline)
            if retried.strip() == reply.strip():
                raise _unusable(f"the model repeated its unusable reply when told why: {first}", reply) from first
            try:
                step, constraints = parse_reply(retried, request.admissible_skills, request.admissible_constraints)
            except ReplyError as second:
                raise _unusable(f"the reply did not parse twice: {first}; then {second}", retried) from second
        return plan_response(
            request,
            step,
            constraints,
            backend=self.name,
            model=self.model_id,
            started=start,
            prompt=f"{messages[0]['content']}\n\n{messages[1]['content']}",
            include_prompt=self.settings.include_prompt,
        )

    async def check_health(self) -> dict:
        """The endpoint answers ``GET /models`` (every OpenAI-compatible server has it) with 200."""
        where = f"{self.settings.openai_base_url}/models"
        try:
            response = await self._client.get("/models", timeout=min(5.0, self.settings.openai_timeout_s))
        except httpx.HTTPError as exc:
            raise RuntimeError(
                f"the openai endpoint does not answer: GET {where}: {type(exc).__name__}: {exc}"
            ) from exc
        if response.status_code != 200:
            raise RuntimeError(f"the openai endpoint answered GET {where} with {response.status_code}")
        return {"endpoint": self.settings.openai_base_url, "endpoint_answers": True}

    async def close(self) -> None:
        await self._client.aclose()
