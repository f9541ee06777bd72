"""Records an episode for its film: the frames taken (the detector's, and one every Δt of sim time
between them), the running skill and its constraints from the episode's event stream, and on each
frame the verdict of the latest detector tick (green: every constraint answered "yes"; red: some
answered "no", C.4). The frame a tick judged carries that tick's answers; the frames after it carry
its verdict until the next tick; frames before the episode's first tick have none.

Wire it to an episode with two callbacks: ``on_event(kind, sim_time_s, data)`` as (or beside)
the episode's event sink, and ``on_frame(image, sim_time_s)`` wherever the engine fetches a frame
for the detector. ``write`` renders the film at real speed (``render.real_time``).
"""

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.clients import Frame, SimClient, SimSession
from orchestrator.clients.wrapping import ForwardingSimSession
from orchestrator.engine.episode import EpisodeServices
from orchestrator.engine.observe import choose_camera
from orchestrator.films.render import Verdict, VideoFormat, VideoFrame, encode_video, write_video
from schemas.sim import (
    CheckResponse,
    SessionCreate,
    StepResponse,
)

_SAME_INSTANT_S = 1e-6


class EpisodeVideoRecorder:
    def __init__(self, max_frames: int = 5000) -> None:
        self.max_frames = max_frames
        self.skill: str | None = None
        self.constraints: tuple[str, ...] = ()
        self.verdict: Verdict | None = None  # of the latest detector tick
        self.violated: tuple[str, ...] = ()
        self.verdict_time_s: float | None = None
        self._frames: list[VideoFrame] = []
        self._last_judged = False  # the last frame carries its own tick's answers
        self.dropped = 0

    def on_frame(self, image: np.ndarray | bytes, sim_time_s: float | None) -> None:
        if len(self._frames) >= self.max_frames:
            self.dropped += 1
            return
        time_s = sim_time_s if sim_time_s is not None else (self._frames[-1].time_s if self._frames else 0.0)
        self._frames.append(
            VideoFrame(image, time_s, self.skill, self.constraints, self.verdict, self.violated, self.verdict_time_s)
        )
        self._last_judged = False

    def on_event(self, kind: str, sim_time_s: float | None, data: dict[str, Any]) -> None:
        if kind == "step_started":
            self.skill = data.get("skill")
            self.constraints = tuple(data.get("constraints") or ())
        elif kind == "step_ended":
            self.skill = None
        elif kind == "detector_tick":
            self._attach_verdict(sim_time_s, data.get("answers") or [])

    def _attach_verdict(self, sim_time_s: float | None, answers: Sequence[dict[str, Any]]) -> None:
        if not answers:
            return
        violated = tuple(a["constraint"] for a in answers if not a.get("satisfied"))
        self.verdict, self.violated = ("violation" if violated else "satisfied"), violated
        self.verdict_time_s = sim_time_s
        if not self._frames or self._last_judged:
            return
        last = self._frames[-1]
        if sim_time_s is not None and abs(last.time_s - sim_time_s) > _SAME_INSTANT_S:
            return  # the tick judged no frame filmed here: later frames carry its verdict
        asked = tuple(a["constraint"] for a in answers)
        self._frames[-1] = VideoFrame(
            last.image, last.time_s, last.skill, asked or last.constraints, self.verdict, violated, sim_time_s
        )
        self._last_judged = True

    @property
    def frames(self) -> list[VideoFrame]:
        return list(self._frames)

    def write(self, path: str | Path, fps: float = 5.0) -> Path:
        return write_video(self._frames, path, fps)

    def encode(self, fmt: VideoFormat = "mp4", fps: float = 5.0) -> bytes:
        return encode_video(self._frames, fmt, fps)


class _RecordingSession(ForwardingSimSession):
    """A sim session that hands every frame it fetches to the recorder and, between detector
    frames, fetches one itself every ``period_s`` of sim time, so unmonitored steps are filmed too.
    Everything else goes to the session it wraps."""

    def __init__(
        self, inner: SimSession, recorder: EpisodeVideoRecorder, camera: str, size: int, period_s: float
    ) -> None:
        super().__init__(inner)
        self._recorder = recorder
        self._camera, self._size, self._period_s = camera, size, period_s
        self._last_frame_s: float | None = None

    async def frame(self, *, camera: str, size: int) -> Frame:
        frame = await self.inner.frame(camera=camera, size=size)
        self._recorder.on_frame(frame.image, frame.sim_time_s)
        self._last_frame_s = frame.sim_time_s
        return frame

    async def check(self, constraints: list[str]) -> CheckResponse:
        truth = await self.inner.check(constraints)
        if self._last_frame_s is None or abs(self._last_frame_s - truth.sim_time_s) > _SAME_INSTANT_S:
            await self.frame(camera=self._camera, size=self._size)  # ground-truth answers: film what they judged
        return truth

    async def step(self, dt_s: float) -> StepResponse:
        response = await self.inner.step(dt_s)
        if self._last_frame_s is None or response.sim_time_s - self._last_frame_s >= self._period_s - 1e-6:
            await self.frame(camera=self._camera, size=self._size)
        return response


class _RecordingSim:
    """A sim whose sessions are filmed (a ``SimClient``)."""

    def __init__(
        self, inner: SimClient, recorder: EpisodeVideoRecorder, camera: str, size: int, period_s: float
    ) -> None:
        self.inner, self.args = inner, (recorder, camera, size, period_s)

    async def create_session(self, spec: SessionCreate) -> SimSession:
        session = await self.inner.create_session(spec)
        recorder, camera, size, period_s = self.args
        cameras = getattr(getattr(session, "info", None), "cameras", None) or []
        # The episode's own rule (detector frames it films are the episode's own, whatever camera they asked).
        return _RecordingSession(session, recorder, choose_camera(camera, cameras), size, period_s)

    async def close_session(self, session_id: str) -> None:
        await self.inner.close_session(session_id)


def recording_services(
    services: EpisodeServices,
    recorder: EpisodeVideoRecorder,
    *,
    camera: str = "auto",
    size: int = 224,
    period_s: float = 0.2,
) -> EpisodeServices:
    """The episode's services with the sim filmed for ``recorder``; chain ``recorder.on_event`` into
    the episode's event sink. This is how ``doremi video`` (and a task's video endpoint) record."""
    return EpisodeServices(
        planner=services.planner,
        detector=services.detector,
        sim=_RecordingSim(services.sim, recorder, camera, size, period_s),
    )
