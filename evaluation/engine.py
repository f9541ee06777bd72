"""The episode runner of a sweep: the planner, detector and sim apps in this process behind ASGI
transports (the orchestrator's one stack builder, ``orchestrator/stack.py``), and the
orchestrator's episode engine over them (no sockets, no REST hops between processes). Each worker
process of a sweep builds one stack and runs its episodes one by one on its own event loop.

``apps`` replaces the three services by prebuilt ASGI apps (``planner``, ``sim``, optionally
``detector``), e.g. test doubles; ``wait_ready=False`` for apps without the service kit's
backend load.

``detector_settings`` are the in-process detector's other settings (``DetectorSettings`` fields,
e.g. ``scene_models``: Table 5 runs the room on the tabletop weights).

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
        detector_settings: dict[str, Any] | None = None,
        orchestrator_overrides: dict[str, Any] | None = None,
        apps: dict[str, FastAPI] | None = None,
        wait_ready: bool = True,
    ) -> None:
        from orchestrator.config import OrchestratorSettings

        self.planner_backend = planner_backend
        self.detector_backend = detector_backend
        self.detector_settings = detector_settings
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

    async def _open(self) -> None:
        from orchestrator.stack import SERVICES, open_stack

        # prebuilt apps: exactly those services; else all three, the detector unless told "none"
        names = [name for name in SERVICES if self.apps is None or name in self.apps]
        if self.detector_backend == NO_DETECTOR:
            names = [name for name in names if name != "detector"]
        self.services = await self._exit.enter_async_context(
            open_stack(
                self.settings,
                apps=self.apps,
                include=names,
                planner_backend=self.planner_backend,
                detector_backend=self.detector_backend,
                detector_settings=self.detector_settings,
                wait_ready=self.wait_ready,
            )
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
        from orchestrator.grounding import ground_task, grounded_task
        from orchestrator.policies import make_policy

        task = grounded_task(task, await ground_task(task, services.planner))  # a refusal: InstructionRefused
        episode = Episode(task, services, make_clock(task.clock), self.settings, policy=make_policy(task), emit=emit)
        return await episode.run()

    def close(self) -> None:
        try:
            self._loop.run(self._exit.aclose())
        finally:
            self.services = None
            self._loop.close()
