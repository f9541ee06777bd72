"""A sim session that forwards every call to the session it wraps: the base of the wrappers that
watch or re-judge an episode's world (the film recorder in ``orchestrator/films/recorder.py``, the
consistency probe in ``evaluation/consistency.py``). A subclass overrides only the calls it
intercepts; every other verb of :class:`~orchestrator.clients.protocols.SimSession` is written
out here once, so the wrapper still satisfies the protocol."""

from orchestrator.clients.protocols import Frame, SimSession
from schemas.sim import AbortResponse, CheckResponse, SessionInfo, SkillStatus, StateResponse, StepResponse


class ForwardingSimSession:
    def __init__(self, inner: SimSession) -> None:
        self.inner = inner

    @property
    def info(self) -> SessionInfo:
        return self.inner.info

    @property
    def id(self) -> str:
        return self.inner.id

    async def start_skill(self, skill: str) -> SkillStatus:
        return await self.inner.start_skill(skill)

    async def step(self, dt_s: float) -> StepResponse:
        return await self.inner.step(dt_s)

    async def abort(self) -> AbortResponse:
        return await self.inner.abort()

    async def frame(self, *, camera: str, size: int) -> Frame:
        return await self.inner.frame(camera=camera, size=size)

    async def state(self) -> StateResponse:
        return await self.inner.state()

    async def check(self, constraints: list[str]) -> CheckResponse:
        return await self.inner.check(constraints)

    async def close(self) -> None:
        await self.inner.close()
