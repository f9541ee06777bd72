"""The episode runner of a sweep: the planner, detector and sim apps in this process behind ASGI
transports, and the orchestrator's episode engine over them (no sockets, no REST hops between
processes). Each worker process of a sweep builds one stack and runs its episodes one by one on
its own event loop.

``apps`` replaces the three services by prebuilt ASGI apps (``planner``, ``sim``, optionally
``detector``), e.g. test doubles; ``wait_ready=False`` for apps without the service kit's
backend load.

``detector_backend="none"`` loads no detector: every task must then ask for ``detector="oracle"``
(ground-truth answers), which is what a machine without a usable VLM can still evaluate.
"""

import asyncio
from contextlib import AsyncExitStack
from typing import Any

from fastapi import FastAPI

from schemas.orchestrator import EpisodeResult, TaskCreate

NO_DETECTOR = "none"


class InProcessStack:
    def __init__(
        self,
        planner_backend: str | None = None,
        detector_backend: str | None = None,
        orchestrator_overrides: dict[str, Any] | None = None,
        apps: dict[str, FastAPI] | None = None,
        wait_ready: bool = True,
    ) -> None:
        from orchestrator.config import OrchestratorSettings

        self.planner_backend = planner_backend
        self.detector_backend = detector_backend
        self.apps = apps
        self.wait_ready = wait_ready
        self.settings = OrchestratorSettings(db_path=":memory:", **(orchestrator_overrides or {}))
        self._loop = asyncio.Runner()
        self._exit = AsyncExitStack()
        self.services = None
        try:
            self._loop.run(self._open())
        except BaseException:
            self.close()
            raise

    def _service_apps(self) -> dict[str, FastAPI]:
        from services.planner.config import PlannerSettings
        from services.planner.main import create_app as planner_app
        from services.sim.config import SimSettings
        from services.sim.main import create_app as sim_app

        apps = {
            "planner": planner_app(
                PlannerSettings(**({"backend": self.planner_backend} if self.planner_backend else {}))
            ),
            "sim": sim_app(SimSettings()),
        }
        if self.detector_backend != NO_DETECTOR:
            from services.detector.config import DetectorSettings
            from services.detector.main import create_app as detector_app

            apps["detector"] = detector_app(
                DetectorSettings(**({"backend": self.detector_backend} if self.detector_backend else {}))
            )
        return apps

    async def _open(self) -> None:
        from orchestrator.clients import DetectorClient, PlannerClient, RetryPolicy, SimClient
        from orchestrator.engine import EpisodeServices
        from services.common.testing import running_app

        s = self.settings
        retry = RetryPolicy(s.retries, s.backoff_base_s, s.backoff_max_s)
        apps = dict(self.apps) if self.apps is not None else self._service_apps()
        if self.detector_backend == NO_DETECTOR:
            apps.pop("detector", None)
        http = {
            name: await self._exit.enter_async_context(
                running_app(app, base_url=f"http://{name}", wait_ready=self.wait_ready)
            )
            for name, app in apps.items()
        }
        planner_http, sim_http = http["planner"], http.get("sim")
        detector = None
        if "detector" in http:
            detector = DetectorClient(http["detector"], timeout_s=s.detector_timeout_s, retry=retry)
        self.services = EpisodeServices(
            planner=PlannerClient(planner_http, timeout_s=s.planner_timeout_s, retry=retry),
            detector=detector,
            sim=None if sim_http is None else SimClient(sim_http, timeout_s=s.sim_timeout_s, retry=retry),
        )

    def run(self, task: TaskCreate, emit=None, services=None) -> EpisodeResult:
        """One episode; ``services`` replaces the stack's clients for it (wrappers that observe them)."""
        if self.services is None:
            raise RuntimeError("the in-process stack is closed")
        if self.services.detector is None and task.detector != "oracle":
            raise ValueError("this stack has no detector (detector_backend='none'): the task needs detector='oracle'")
        return self._loop.run(self._episode(task, emit, services or self.services))

    async def _episode(self, task: TaskCreate, emit, services) -> EpisodeResult:
        from orchestrator.clock import make_clock
        from orchestrator.engine import Episode
        from orchestrator.policies import make_policy

        episode = Episode(task, services, make_clock(task.clock), self.settings, policy=make_policy(task), emit=emit)
        return await episode.run()

    def close(self) -> None:
        try:
            self._loop.run(self._exit.aclose())
        finally:
            self.services = None
            self._loop.close()
