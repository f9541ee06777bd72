"""The OpenAI-compatible endpoint: chat completions (the D.2 prompt) and text completions (the
fine-tuned planner's short prompt), each within what is left of one plan's budget, with a JSON
schema where ``PLANNER_OPENAI_STRUCTURED`` asks for one (``structured.py``)."""

import asyncio
import logging
from dataclasses import dataclass

import httpx

from services.common.errors import ServiceError
from services.planner.backends.openai.structured import response_format
from services.planner.config import PlannerSettings

log = logging.getLogger("doremi.planner.openai")

REFUSALS = (400, 422)
"""What a server answers a request field it does not know (vLLM, llama.cpp: 400; FastAPI-based
servers such as ``transformers serve``: 422)."""


@dataclass
class Budget:
    """One plan's budget: its deadline (event-loop time) and the completions it got so far."""

    deadline: float
    completions: int = 0

    @classmethod
    def starting_now(cls, seconds: float) -> "Budget":
        return cls(asyncio.get_running_loop().time() + seconds)

    def left(self) -> float:
        return self.deadline - asyncio.get_running_loop().time()


class Endpoint:
    def __init__(self, settings: PlannerSettings) -> None:
        self.settings = settings
        self.structured_refused = False
        """Set when the server refused a JSON schema under ``auto``: later requests go without one."""
        headers = {}
        if settings.openai_api_key is not None:
            headers["Authorization"] = f"Bearer {settings.openai_api_key.get_secret_value()}"
        self.client = httpx.AsyncClient(
            base_url=settings.openai_base_url, headers=headers, timeout=settings.openai_timeout_s
        )

    def _wants_schema(self) -> bool:
        mode = self.settings.openai_structured
        return mode == "json_schema" or (mode == "auto" and not self.structured_refused)

    async def chat(self, messages: list[dict], budget: Budget, schema: tuple[str, dict] | None = None) -> str:
        """The assistant's reply to ``messages``; ``schema`` (name, JSON schema) constrains it
        where the settings and the server allow."""
        body = {
            "model": self.settings.openai_model,
            "messages": messages,
            "temperature": 0,
            "max_tokens": self.settings.openai_max_tokens,
        }
        if schema is not None and self._wants_schema():
            response = await self._post(
                "/chat/completions", {**body, "response_format": response_format(*schema)}, budget
            )
            if response.status_code not in REFUSALS or self.settings.openai_structured == "json_schema":
                return self._content(response, "/chat/completions", budget, structured=True)
            self.structured_refused = True
            log.warning(
                "%s refused a JSON schema (%s: %s); free text from now on (PLANNER_OPENAI_STRUCTURED=auto)",
                self.settings.openai_base_url,
                response.status_code,
                response.text[:200],
            )
        return self._content(await self._post("/chat/completions", body, budget), "/chat/completions", budget)

    async def complete(self, prompt: str, budget: Budget, stop: list[str]) -> str:
        """The text a plain completion of ``prompt`` gives, up to the first of ``stop``."""
        body = {
            "model": self.settings.openai_model,
            "prompt": prompt,
            "temperature": 0,
            "max_tokens": self.settings.openai_max_tokens,
            "stop": stop,
        }
        return self._content(await self._post("/completions", body, budget), "/completions", budget)

    async def _post(self, path: str, body: dict, budget: Budget) -> httpx.Response:
        where = f"{self.settings.openai_base_url}{path}"
        left = budget.left()
        try:
            async with asyncio.timeout(max(0.0, left)):
                return await self.client.post(path, json=body, timeout=max(0.001, left))
        except (httpx.TimeoutException, TimeoutError) as exc:
            raise ServiceError(
                504,
                "Upstream LLM timed out",
                f"{where} gave no answer within the plan's budget of {self.settings.openai_timeout_s:g} s "
                "(PLANNER_OPENAI_TIMEOUT_S)",
            ) from exc
        except httpx.HTTPError as exc:
            raise ServiceError(502, "Upstream LLM unreachable", f"{where}: {type(exc).__name__}: {exc}") from exc

    def _content(self, response: httpx.Response, path: str, budget: Budget, structured: bool = False) -> str:
        where = f"{self.settings.openai_base_url}{path}"
        if response.status_code != 200:
            hint = " to a request with a JSON schema (PLANNER_OPENAI_STRUCTURED=json_schema)" if structured else ""
            raise ServiceError(
                502,
                "Upstream LLM error",
                f"{where} answered {response.status_code}{hint}: {response.text[:300]}",
                extensions={"upstream_status": response.status_code},
            )
        budget.completions += 1
        chat = path == "/chat/completions"
        try:
            choice = response.json()["choices"][0]
            content = choice["message"]["content"] if chat else choice["text"]
        except (ValueError, KeyError, IndexError, TypeError) as exc:
            field = "choices[0].message.content" if chat else "choices[0].text"
            raise ServiceError(502, "Upstream LLM error", f"{where} answered without {field}") from exc
        if not isinstance(content, str):
            raise ServiceError(502, "Upstream LLM error", f"{where} answered a non-text message content")
        return content

    async def close(self) -> None:
        await self.client.aclose()
