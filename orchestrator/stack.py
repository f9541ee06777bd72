"""The service stack of an episode: its planner, detector and sim clients (``EpisodeServices``).

Each service is reached at the URL given for it or, without one, is its own app started in this
process behind an ``httpx.ASGITransport`` (no sockets; the app's lifespan loads its backend as a
deployment would). Every caller builds its stack here:

- the orchestrator app (``orchestrator/main.py``): the ``ORCH_*_URL`` of the three services, one
  pooled client each, shared by all episodes;
- ``doremi run`` (``orchestrator/cli.py``): the URLs it was given, the rest in-process;
- ``doremi eval`` (``evaluation/engine.py``): all in-process, one stack per worker process;
- the tests: prebuilt fake apps (``apps=``), or ``clients_over`` on httpx clients they made.

Every call carries the orchestrator's service token, if it has one (``ORCH_SERVICE_TOKEN``,
services/common/auth.py). Every call of every client follows one fault policy, :class:`CallPolicy` — the per-service
timeouts and the retries of ``OrchestratorSettings`` (orchestrator/README.md "Fault policy").

    async with open_stack(settings, urls={"sim": "http://127.0.0.1:8103"}) as services:
        result = await Episode(task, services, clock, settings, policy=make_policy(task)).run()
"""

from collections.abc import AsyncIterator, Iterable, Mapping
from contextlib import AsyncExitStack, asynccontextmanager
from dataclasses import dataclass
from typing import Literal

import httpx
from fastapi import FastAPI

from orchestrator.clients import HttpDetectorClient, HttpPlannerClient, HttpSimClient, RetryPolicy
from orchestrator.clients.replicas import ReplicaTransport, split_urls
from orchestrator.config import OrchestratorSettings
from orchestrator.engine.episode import EpisodeServices

ServiceName = Literal["planner", "detector", "sim"]

# The order services are opened in (and closed in reverse): the sim before the detector, whose
# compact weights take the longest to load.
SERVICES: tuple[ServiceName, ...] = ("planner", "sim", "detector")

# Connections to a service given by URL: enough for many concurrent episodes of the orchestrator app.
POOL_LIMITS = httpx.Limits(max_connections=64, max_keepalive_connections=32)

_CLIENTS = {"planner": HttpPlannerClient, "detector": HttpDetectorClient, "sim": HttpSimClient}

# The services that may run as several replicas (stateless); a sim session lives in one process.
REPLICATED: tuple[ServiceName, ...] = ("planner", "detector")


@dataclass(frozen=True)
class CallPolicy:
    """The fault policy of the service calls: a timeout per service and one retry policy."""

    timeouts_s: Mapping[str, float | None]
    retry: RetryPolicy

    @classmethod
    def from_settings(cls, settings: OrchestratorSettings) -> "CallPolicy":
        """The policy every stack uses: ``ORCH_{PLANNER,DETECTOR,SIM}_TIMEOUT_S``, ``ORCH_RETRIES``,
        ``ORCH_BACKOFF_BASE_S``, ``ORCH_BACKOFF_MAX_S``. No planner timeout: the planner's own."""
        return cls(
            timeouts_s={
                "planner": settings.planner_timeout_s,
                "detector": settings.detector_timeout_s,
                "sim": settings.sim_timeout_s,
            },
            retry=RetryPolicy(settings.retries, settings.backoff_base_s, settings.backoff_max_s),
        )

    @classmethod
    def uniform(cls, timeout_s: float, retry: RetryPolicy) -> "CallPolicy":
        """One timeout for every service (tests with fake services)."""
        return cls(timeouts_s=dict.fromkeys(_CLIENTS, timeout_s), retry=retry)


def needed_services(detector_mode: str) -> tuple[ServiceName, ...]:
    """The services an episode with this detector mode talks to: an ``oracle`` episode asks the
    sim's ground truth instead of a detector (the paper's upper bound), so it needs none."""
    return SERVICES if detector_mode == "service" else tuple(name for name in SERVICES if name != "detector")


def configured_urls(settings: OrchestratorSettings) -> dict[str, str]:
    """The service URLs of the settings (``ORCH_PLANNER_URL`` ...), as ``open_stack`` takes them."""
    return {"planner": settings.planner_url, "detector": settings.detector_url, "sim": settings.sim_url}


def url_client(name: str, url: str, settings: OrchestratorSettings) -> httpx.AsyncClient:
    """A pooled client of the service at ``url``; several comma-separated URLs of the planner or the
    detector are its replicas, requests spread over the healthy ones (``clients/replicas.py``)."""
    urls = split_urls(url)
    if len(urls) == 1:
        return httpx.AsyncClient(base_url=urls[0], limits=POOL_LIMITS)
    if name not in REPLICATED:
        raise ValueError(f"the {name} takes one URL, got {len(urls)}: only {' and '.join(REPLICATED)} have replicas")
    transport = ReplicaTransport(urls, limits=POOL_LIMITS, cooldown_s=settings.replica_cooldown_s)
    return httpx.AsyncClient(base_url=f"http://{name}", transport=transport)


def clients_over(http: Mapping[str, httpx.AsyncClient], policy: CallPolicy) -> EpisodeServices:
    """The episode's clients on open httpx clients, one per service name; a service missing from
    ``http`` is None in the bundle (a stack without a detector runs ``detector="oracle"`` tasks)."""
    made = {
        name: cls(http[name], timeout_s=policy.timeouts_s[name], retry=policy.retry) if name in http else None
        for name, cls in _CLIENTS.items()
    }
    return EpisodeServices(**made)


def service_app(name: str, backend: str | None = None, settings: Mapping[str, object] | None = None) -> FastAPI:
    """The service's own app with its default settings (``PLANNER_*`` ... from the environment),
    ``backend`` overriding its backend (planner, detector) and ``settings`` other fields of its
    settings. Imported here, when needed: a stack given URLs never loads torch or MuJoCo."""
    overrides = {**(settings or {}), **({"backend": backend} if backend else {})}
    if name == "planner":
        from services.planner.config import PlannerSettings
        from services.planner.main import create_app

        return create_app(PlannerSettings(**overrides))
    if name == "detector":
        from services.detector.config import DetectorSettings
        from services.detector.main import create_app

        return create_app(DetectorSettings(**overrides))
    if name == "sim":
        from services.sim.config import SimSettings
        from services.sim.main import create_app

        return create_app(SimSettings())
    raise ValueError(f"unknown service {name!r}; valid: {', '.join(SERVICES)}")


@asynccontextmanager
async def open_stack(
    settings: OrchestratorSettings,
    *,
    urls: Mapping[str, str | None] | None = None,
    apps: Mapping[str, FastAPI] | None = None,
    include: Iterable[str] = SERVICES,
    planner_backend: str | None = None,
    detector_backend: str | None = None,
    planner_settings: Mapping[str, object] | None = None,
    detector_settings: Mapping[str, object] | None = None,
    wait_ready: bool = True,
) -> AsyncIterator[EpisodeServices]:
    """``async with open_stack(settings, ...) as services``: the clients of the services in
    ``include`` (the others are None), closed — and in-process apps shut down — on exit.

    Each service is, first found: its URL in ``urls`` (a pooled ``httpx.AsyncClient``), its app in
    ``apps`` (e.g. a test double), or its own app (:func:`service_app`, with ``planner_backend`` /
    ``detector_backend``, and ``planner_settings`` / ``detector_settings`` for an in-process planner's
    or detector's other settings, e.g. the detector's weights per scene). An
    in-process app's lifespan is entered and, with ``wait_ready``, its backend load awaited (a
    failed load raises ``RuntimeError`` with the reason); pass ``wait_ready=False`` for apps
    without the service kit's load.
    """
    from services.common.testing import running_app

    urls, apps = urls or {}, apps or {}
    backends = {"planner": planner_backend, "detector": detector_backend}
    wanted = set(include)
    if unknown := wanted - set(SERVICES):
        raise ValueError(f"unknown service(s) {', '.join(sorted(unknown))}; valid: {', '.join(SERVICES)}")
    token = settings.service_bearer()
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    async with AsyncExitStack() as exit_stack:
        http: dict[str, httpx.AsyncClient] = {}
        for name in SERVICES:
            if name not in wanted:
                continue
            if urls.get(name):
                client = url_client(name, urls[name], settings)
            else:
                own = {"planner": planner_settings, "detector": detector_settings}.get(name)
                app = apps[name] if name in apps else service_app(name, backends.get(name), own)
                client = running_app(app, base_url=f"http://{name}", wait_ready=wait_ready)
            http[name] = await exit_stack.enter_async_context(client)
            http[name].headers.update(headers)
        yield clients_over(http, CallPolicy.from_settings(settings))
