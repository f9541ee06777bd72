"""``openai``: any OpenAI-compatible endpoint (GPT-4 as in paper 4.1, vLLM, llama.cpp,
``transformers serve``, Ollama) at temperature 0; the reply is parsed and validated against the
admissible skills and constraints, else a 502 problem.

The prompt (``PLANNER_OPENAI_PROMPT``, ``prompts.py``): the paper's D.2 prompt as chat messages, or
the fine-tuned planner's short prompt as a text completion for a server that serves that model.
Constrained output (``PLANNER_OPENAI_STRUCTURED``, ``structured.py``): a JSON schema of the
admissible steps and constraint phrases where the server honours one.

One budget per plan: ``PLANNER_OPENAI_TIMEOUT_S`` bounds the whole plan, its completions
included (the retry gets what is left), and the backend advertises it plus a margin as its
``plan_timeout_s`` on ``/readyz``, which the orchestrator's plan timeout defaults to: the
backend's budget always fits inside the orchestrator's. A D.2 reply that does not parse is retried
once with the error appended (a different request); nothing else is retried: at temperature 0 the
same request gets the same reply, so a 502 is a deterministic failure, which the orchestrator never
retries either, and the short prompt's unusable answer is the answer. Every 502 of an unusable
reply says how many completions the plan got (``extensions.completions``).
"""

import time

import httpx

from language.goals import GoalError, parse_goal
from schemas.planner import GroundRequest, GroundResponse, PlanRequest, PlanResponse
from services.common.errors import ServiceError
from services.planner.backends.base import PlannerBackend
from services.planner.backends.hf.names import Hidden, Names
from services.planner.backends.openai import prompts
from services.planner.backends.openai.endpoint import Budget, Endpoint
from services.planner.backends.openai.replies import ReplyError, goal_text, parse_reply, parse_short_answer
from services.planner.backends.openai.structured import goal_schema, plan_schema
from services.planner.config import PlannerSettings
from services.planner.goal_grounding import ground_response, model_candidates
from services.planner.responses import plan_response

PLAN_MARGIN_S = 5.0
"""What ``plan_timeout_s`` adds to the plan's budget: the prompt, the parsing and the answer."""
MIN_RETRY_S = 1.0
"""The least budget left worth a retry; with less, the first reply's error is the answer."""


def _unusable(detail: str, reply: str, budget: Budget) -> ServiceError:
    return ServiceError(
        502,
        "Upstream LLM reply unusable",
        f"{detail} (last reply: {reply[:200]!r})",
        extensions={"reply": reply[:500], "completions": budget.completions},
    )


class OpenAIPlanner(PlannerBackend):
    name = "openai"

    def __init__(self, settings: PlannerSettings) -> None:
        self.settings = settings
        self.model_id = settings.openai_model
        # one budget for the plan, both completions included (module docstring)
        self.plan_timeout_s = settings.openai_timeout_s + PLAN_MARGIN_S
        self.endpoint = Endpoint(settings)

    async def plan(self, request: PlanRequest) -> PlanResponse:
        start = time.perf_counter()
        budget = Budget.starting_now(self.settings.openai_timeout_s)
        if self.settings.openai_prompt == "short":
            hidden = Hidden.of(request)  # the fine-tuned model reads slots, not names (hf/names.py)
            prompt = prompts.short_plan_prompt(hidden.request)
            reply = await self.endpoint.complete(prompt, budget, prompts.SHORT_PLAN_STOP)
            try:
                step, constraints = parse_short_answer(
                    reply, hidden.request.admissible_skills, hidden.request.admissible_constraints
                )
            except ReplyError as exc:
                raise _unusable(f"the answer did not parse: {exc}", reply, budget) from exc
            step, constraints = hidden.skill(step), hidden.constraints(constraints)
        else:
            step, constraints, prompt = await self._plan_d2(request, budget)
        return plan_response(
            request,
            step,
            constraints,
            backend=self.name,
            model=self.model_id,
            started=start,
            prompt=prompt,
            include_prompt=self.settings.include_prompt,
        )

    async def _plan_d2(self, request: PlanRequest, budget: Budget) -> tuple[str, list[str], str]:
        messages = prompts.plan_messages(request)
        prompt = f"{messages[0]['content']}\n\n{messages[1]['content']}"
        schema = ("next_step", plan_schema(request))
        reply = await self.endpoint.chat(messages, budget, schema)
        try:
            return (*parse_reply(reply, request.admissible_skills, request.admissible_constraints), prompt)
        except ReplyError as first:
            if budget.left() < MIN_RETRY_S:
                raise _unusable(
                    f"the reply did not parse: {first}, and the plan's budget is spent", reply, budget
                ) from first
            messages += [
                {"role": "assistant", "content": reply},
                {"role": "user", "content": prompts.correction(str(first))},
            ]
            retried = await self.endpoint.chat(messages, budget, schema)
            if retried.strip() == reply.strip():
                raise _unusable(
                    f"the model repeated its unusable reply when told why: {first}", reply, budget
                ) from first
            try:
                return (*parse_reply(retried, request.admissible_skills, request.admissible_constraints), prompt)
            except ReplyError as second:
                raise _unusable(f"the reply did not parse twice: {first}; then {second}", retried, budget) from second

    async def ground(self, request: GroundRequest) -> GroundResponse:
        """With ``PLANNER_OPENAI_GROUND=model``, the model names one of the scene's candidate
        canonical instructions (``candidates.py``: over the objects the instruction mentions, or all
        the scene's); ``parse_goal`` reads it, and the route's shared check (``goal_grounding.checked``)
        then holds it to the instruction's mentions, as every backend's grounding is held. A reply
        that reads as no goal is a 502. With ``rules`` (the default), the paraphrase rules ground."""
        if self.settings.openai_ground == "rules":
            return await super().ground(request)
        start = time.perf_counter()
        candidates = model_candidates(request)
        budget = Budget.starting_now(self.settings.openai_timeout_s)
        if self.settings.openai_prompt == "short":
            names = Names.of_candidates(request.instruction, candidates)
            reply = await self.endpoint.complete(prompts.short_goal_prompt(request, names), budget, prompts.SHORT_STOP)
            reply = names.show(reply)
        else:
            reply = await self.endpoint.chat(
                prompts.goal_messages(request, candidates), budget, ("goal", goal_schema(candidates))
            )
        try:
            goal = parse_goal(goal_text(reply))
        except (ReplyError, GoalError) as exc:
            raise _unusable(f"the reply names no goal: {exc}", reply, budget) from exc
        return ground_response(
            request, goal, backend=self.name, model=self.model_id, started=start, grounded_by="model"
        )

    async def check_health(self) -> dict:
        """The endpoint answers ``GET /models`` (every OpenAI-compatible server has it) with 200."""
        where = f"{self.settings.openai_base_url}/models"
        try:
            response = await self.endpoint.client.get("/models", timeout=min(5.0, self.settings.openai_timeout_s))
        except httpx.HTTPError as exc:
            raise RuntimeError(
                f"the openai endpoint does not answer: GET {where}: {type(exc).__name__}: {exc}"
            ) from exc
        if response.status_code != 200:
            raise RuntimeError(f"the openai endpoint answered GET {where} with {response.status_code}")
        return {"endpoint": self.settings.openai_base_url, "endpoint_answers": True}

    async def close(self) -> None:
        await self.endpoint.close()
