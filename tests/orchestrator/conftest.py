import dataclasses
import os

os.environ.setdefault("MUJOCO_GL", "osmesa")


import httpx  # noqa: E402
import pytest  # noqa: E402

from orchestrator.clients import RetryPolicy  # noqa: E402
from orchestrator.clock import make_clock  # noqa: E402
from orchestrator.config import OrchestratorSettings  # noqa: E402
from orchestrator.engine import Episode, EpisodeServices  # noqa: E402
from orchestrator.policies import make_policy  # noqa: E402
from orchestrator.stack import CallPolicy, clients_over  # noqa: E402
from schemas.orchestrator import TaskCreate  # noqa: E402
from tests.orchestrator.fakes import FakeDetector, FakePlanner, FakeSim  # noqa: E402

FAST_RETRY = RetryPolicy(retries=2, backoff_base_s=0.001, backoff_max_s=0.002)
FAST_POLICY = CallPolicy.uniform(5, FAST_RETRY)


def asgi_client(app, name: str) -> httpx.AsyncClient:
    return httpx.AsyncClient(transport=httpx.ASGITransport(app=app), base_url=f"http://{name}")


@pytest.fixture
def settings(tmp_path) -> OrchestratorSettings:
    return OrchestratorSettings(
        db_path=str(tmp_path / "orch.sqlite3"), backoff_base_s=0.001, backoff_max_s=0.002, retries=2
    )


class FakeStack:
    """The three fake services and the clients on them."""

    def __init__(self, sim: FakeSim | None = None, lie=None) -> None:
        self.sim = sim or FakeSim()
        self.planner = FakePlanner()
        self.detector = FakeDetector(self.sim, lie)
        self.http = {
            "planner": asgi_client(self.planner.app, "planner"),
            "detector": asgi_client(self.detector.app, "detector"),
            "sim": asgi_client(self.sim.app, "sim"),
        }

    def services(self, **override) -> EpisodeServices:
        """Fresh clients on the fakes (the stack's own client builder); ``override`` replaces some."""
        return dataclasses.replace(clients_over(self.http, FAST_POLICY), **override)

    async def aclose(self) -> None:
        for client in self.http.values():
            await client.aclose()


@pytest.fixture
async def fake_stack():
    stacks = []

    def make(**kwargs) -> FakeStack:
        stacks.append(FakeStack(**kwargs))
        return stacks[-1]

    yield make
    for stack in stacks:
        await stack.aclose()


def stack_task(**overrides) -> TaskCreate:
    fields = {
        "task": "stack_in_order",
        "instruction": "Stack blocks in the order of blue, red, and green",
        "seed": 3,
        "policy": "doremi",
        "clock": "fast",
    }
    fields.update(overrides)
    return TaskCreate.model_validate(fields)


async def run_episode(
    spec: TaskCreate, services: EpisodeServices, settings: OrchestratorSettings, events: list | None = None, clock=None
):
    sink = None if events is None else (lambda kind, t, data: events.append((kind, t, data)))
    clock = clock or make_clock(spec.clock, rate=settings.realtime_rate)
    episode = Episode(spec, services, clock, settings, policy=make_policy(spec), emit=sink)
    return episode, await episode.run()


class FaultyService:
    """A respx router in front of a fake app: queued faults per (method, path regex), else forwarded."""

    def __init__(self, app, name: str) -> None:
        import asyncio
        import re

        import respx

        self._re = re
        self._asyncio = asyncio
        self.asgi = httpx.ASGITransport(app=app)
        self.faults: list[tuple[str, str, list]] = []
        self.router = respx.MockRouter(using=None, assert_all_called=False, base_url=f"http://{name}.test")
        self.router.route().mock(side_effect=self._handle)
        self.client = httpx.AsyncClient(
            transport=httpx.MockTransport(self.router.async_handler), base_url=f"http://{name}.test"
        )

    def fail(self, method: str, path_regex: str, *effects) -> None:
        """Queue effects: an exception to raise, an ``httpx.Response``, ``"hang"``, or ``"pass"`` (the
        call reaches the service: faults that start after some calls went through)."""
        self.faults.append((method, path_regex, list(effects)))

    async def _handle(self, request: httpx.Request):
        for method, pattern, effects in self.faults:
            if effects and request.method == method and self._re.search(pattern, request.url.path):
                effect = effects.pop(0)
                if effect == "pass":
                    break
                if effect == "hang":
                    await self._asyncio.sleep(3600)
                if isinstance(effect, Exception):
                    raise effect
                return effect
        return await self.asgi.handle_async_request(request)
