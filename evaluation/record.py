"""``doremi video``: run one episode in-process and write its video (Figures 11-12 style)."""

from pathlib import Path

from evaluation.engine import NO_DETECTOR, InProcessStack
from orchestrator.films.recorder import EpisodeVideoRecorder, recording_services
from orchestrator.films.render import video_format
from schemas.orchestrator import EpisodeResult, TaskCreate


def record_episode(
    task: TaskCreate,
    path: str | Path,
    *,
    planner_backend: str | None = None,
    detector_backend: str | None = None,
    fps: float = 5.0,
    stack: InProcessStack | None = None,
) -> tuple[EpisodeResult, Path]:
    """Run ``task`` and write the video to ``path`` (.mp4 or .gif); ``stack`` reuses an open stack."""
    video_format(path)  # fail on a bad suffix before the episode runs
    if detector_backend is None and task.detector == "oracle":
        detector_backend = NO_DETECTOR
    own = stack is None
    stack = stack or InProcessStack(planner_backend, detector_backend)
    try:
        recorder = EpisodeVideoRecorder()
        services = recording_services(
            stack.services,
            recorder,
            camera=stack.settings.frame_camera,
            size=stack.settings.frame_size,
            period_s=task.detector_period_s,
        )
        result = stack.run(task, emit=recorder.on_event, services=services)
        return result, recorder.write(path, fps)
    finally:
        if own:
            stack.close()
