"""The planner, detector and sim services started in this process (their ``create_app`` behind
ASGI transports), for ``doremi run`` when no service URLs are configured."""

from contextlib import AsyncExitStack

from orchestrator.clients import DetectorClient, PlannerClient, RetryPolicy, SimClient
from orchestrator.config import OrchestratorSettings
from orchestrator.engine import EpisodeServices


class EmbeddedServices:
    """``async with EmbeddedServices(settings, urls, ...) as services``: each service is the URL
    given for it, or, without one, its app started in this process."""

    def __init__(
        self,
        settings: OrchestratorSettings,
        urls: dict[str, str | None],
        *,
        need_detector: bool = True,
        planner_backend: str | None = None,
        detector_backend: str | None = None,
    ) -> None:
        self.settings = settings
        self.urls = urls
        self.need_detector = need_detector
        self.planner_backend = planner_backend
        self.detector_backend = detector_backend
        self.started: list[str] = []
        self._exit = AsyncExitStack()

    def _app(self, name: str):
        if name == "planner":
            from services.planner.config import PlannerSettings
            from services.planner.main import create_app

            return create_app(PlannerSettings(**({"backend": self.planner_backend} if self.planner_backend else {})))
        if name == "detector":
            from services.detector.config import DetectorSettings
            from services.detector.main import create_app

            return create_app(DetectorSettings(**({"backend": self.detector_backend} if self.detector_backend else {})))
        from services.sim.config import SimSettings
        from services.sim.main import create_app

        return create_app(SimSettings())

    async def _client(self, name: str):
        import httpx

        from services.common.testing import running_app

        url = self.urls.get(name)
        if url:
            return await self._exit.enter_async_context(httpx.AsyncClient(base_url=url))
        self.started.append(name)
        return await self._exit.enter_async_context(running_app(self._app(name), base_url=f"http://{name}"))

    async def __aenter__(self) -> EpisodeServices:
        s = self.settings
        retry = RetryPolicy(s.retries, s.backoff_base_s, s.backoff_max_s)
        try:
            planner = PlannerClient(await self._client("planner"), timeout_s=s.planner_timeout_s, retry=retry)
            sim = SimClient(await self._client("sim"), timeout_s=s.sim_timeout_s, retry=retry)
            detector = None
            if self.need_detector:
                detector = DetectorClient(await self._client("detector"), timeout_s=s.detector_timeout_s, retry=retry)
        except BaseException:
            await self._exit.aclose()
            raise
        return EpisodeServices(planner=planner, detector=detector, sim=sim)

    async def __aexit__(self, *exc) -> None:
        await self._exit.aclose()
