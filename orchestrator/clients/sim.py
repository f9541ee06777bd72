"""Sim client over HTTP (it and its sessions satisfy ``protocols.SimClient`` / ``SimSession``).

Reads, checks, abort and close are safe to retry; creating a session, starting a skill and
stepping change the world, so they are retried only when the request never left — except a skill
start, whose fate after a lost answer is read back from the session state."""

from orchestrator.clients.base import ServiceCallError, ServiceClient
from orchestrator.clients.protocols import Frame
from schemas.sim import (
    AbortResponse,
    CheckRequest,
    CheckResponse,
    SessionCreate,
    SessionInfo,
    SkillRequest,
    SkillStatus,
    StateResponse,
    StepRequest,
    StepResponse,
)


class HttpSimClient(ServiceClient):
    service = "sim"

    async def create_session(self, spec: SessionCreate) -> "HttpSimSession":
        response = await self.request(
            "POST", "/v1/sessions", operation="create_session", safe=False, json=spec.model_dump(mode="json")
        )
        return HttpSimSession(self, SessionInfo.model_validate(response.json()))

    async def close_session(self, session_id: str) -> None:
        """Close a session by id (one an earlier process opened); an already closed one is no error."""
        try:
            await self.request("DELETE", f"/v1/sessions/{session_id}", operation="close", safe=True)
        except ServiceCallError as exc:
            if exc.status != 404:
                raise


class HttpSimSession:
    """One sim session: the verbs the episode engine uses (``protocols.SimSession``)."""

    def __init__(self, client: HttpSimClient, info: SessionInfo) -> None:
        self.client = client
        self.info = info
        self.id = info.session_id
        self._base = f"/v1/sessions/{info.session_id}"

    async def start_skill(self, skill: str) -> SkillStatus:
        try:
            response = await self.client.request(
                "POST",
                f"{self._base}/skill",
                operation="start_skill",
                safe=False,
                json=SkillRequest(skill=skill).model_dump(),
            )
        except ServiceCallError as exc:
            if exc.status is not None and exc.status < 500:
                raise
            # The answer was lost or the sim failed mid-call: the session state says whether it started.
            state = await self.state()
            if state.skill.skill == skill and state.skill.state in ("running", "succeeded", "failed"):
                return state.skill
            raise
        return SkillStatus.model_validate(response.json())

    async def step(self, dt_s: float) -> StepResponse:
        response = await self.client.request(
            "POST", f"{self._base}/step", operation="step", safe=False, json=StepRequest(dt_s=dt_s).model_dump()
        )
        return StepResponse.model_validate(response.json())

    async def abort(self) -> AbortResponse:
        response = await self.client.request("POST", f"{self._base}/abort", operation="abort", safe=True)
        return AbortResponse.model_validate(response.json())

    async def frame(self, *, camera: str, size: int) -> Frame:
        response = await self.client.request(
            "GET",
            f"{self._base}/frame",
            operation="frame",
            safe=True,
            params={"camera": camera, "width": size, "height": size, "format": "jpeg"},
        )
        header = response.headers.get("x-sim-time-s")
        return Frame(
            response.content, response.headers.get("content-type", "image/jpeg"), float(header) if header else None
        )

    async def state(self) -> StateResponse:
        response = await self.client.request("GET", f"{self._base}/state", operation="state", safe=True)
        return StateResponse.model_validate(response.json())

    async def check(self, constraints: list[str]) -> CheckResponse:
        response = await self.client.request(
            "POST",
            f"{self._base}/check",
            operation="check",
            safe=True,
            json=CheckRequest(constraints=constraints).model_dump(),
        )
        return CheckResponse.model_validate(response.json())

    async def close(self) -> None:
        await self.client.close_session(self.id)
