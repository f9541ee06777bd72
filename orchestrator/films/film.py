"""Episode films for ``doremi run --video`` and ``GET /v1/tasks/{id}/video`` (paper Figures 11-12).

The sim is filmed through the episode's own services: every frame the detector saw is kept, frames
of unmonitored stretches are taken every Δt, each is bordered by the verdict of the latest detector
tick, green (all its constraints satisfied) or red (a "no"), and captioned with the running skill
and its constraints; the film plays at real speed.
"""

import asyncio
from pathlib import Path
from typing import Any

from orchestrator.config import OrchestratorSettings
from orchestrator.engine import EpisodeServices
from orchestrator.engine.episode import EventSink
from schemas.orchestrator import TaskCreate


class EpisodeFilm:
    def __init__(self, services: EpisodeServices, task: TaskCreate, settings: OrchestratorSettings) -> None:
        from orchestrator.films.recorder import EpisodeVideoRecorder, recording_services

        self.recorder = EpisodeVideoRecorder()
        self.services = recording_services(
            services,
            self.recorder,
            camera=settings.frame_camera,
            size=settings.frame_size,
            period_s=task.detector_period_s,
        )

    def chain(self, emit: EventSink | None) -> EventSink:
        """An event sink that feeds the recorder and then ``emit``."""

        def sink(kind: str, sim_time_s: float | None, data: dict[str, Any]) -> None:
            self.recorder.on_event(kind, sim_time_s, data)
            if emit is not None:
                emit(kind, sim_time_s, data)

        return sink

    async def write(self, path: str | Path) -> Path | None:
        """Encode off the event loop; None when the episode produced no frame (it failed at once)."""
        if not self.recorder.frames:
            return None
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        return await asyncio.to_thread(self.recorder.write, path)


def task_video_path(settings: OrchestratorSettings, task_id: str) -> Path:
    return Path(settings.video_dir) / f"{task_id}.mp4"
