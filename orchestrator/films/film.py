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


def prune_videos(directory: str | Path, *, max_files: int, max_mb: float, keep: Path | None = None) -> list[Path]:
    """The retention limit of the task films (``ORCH_VIDEO_MAX_FILES``, ``ORCH_VIDEO_MAX_MB``): delete
    the oldest ``*.mp4`` until at most ``max_files`` remain and they take at most ``max_mb``; ``keep``
    (the film just written) is never deleted. Returns what was deleted."""
    films = []
    for path in Path(directory).glob("*.mp4"):
        try:
            stat = path.stat()
        except FileNotFoundError:  # deleted meanwhile
            continue
        films.append((stat.st_mtime, path, stat.st_size))
    films.sort()  # oldest first
    total = sum(size for _, _, size in films)
    count, limit_bytes = len(films), max_mb * 1_048_576
    deleted = []
    for _, path, size in films:
        if count <= max_files and total <= limit_bytes:
            break
        if keep is not None and path == Path(keep):
            continue
        path.unlink(missing_ok=True)
        deleted.append(path)
        count, total = count - 1, total - size
    return deleted
