"""Episode films: `GET /v1/tasks/{id}/video` and `doremi run --video` (Figures 11-12)."""

import argparse
import asyncio
import os

import cv2
import numpy as np
import pytest

from orchestrator.cli import register
from orchestrator.config import OrchestratorSettings
from orchestrator.main import create_app
from orchestrator.stack import needed_services, open_stack
from services.common.testing import running_app

DROP_TASK = {
    "task": "stack_in_order",
    "instruction": "Stack blocks in the order of blue, red, and green",
    "seed": 18,
    "disturbances": {"drop_p": 0.3},
    "detector": "oracle",
}
GREEN, RED = np.array([0, 200, 0]), np.array([0, 0, 220])  # BGR, as opencv reads them


def _frames(path) -> list[np.ndarray]:
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            return frames
        frames.append(frame)


def _border(frame: np.ndarray) -> np.ndarray:
    return frame[2, frame.shape[1] // 2].astype(int)


@pytest.mark.slow
async def test_a_task_with_record_video_serves_its_film(tmp_path):
    settings = OrchestratorSettings(db_path=str(tmp_path / "tasks.sqlite3"), video_dir=str(tmp_path / "videos"))
    async with open_stack(settings, include=needed_services("oracle")) as services:
        app = create_app(settings, services=lambda request: services)
        async with running_app(app) as client:
            filmed = (await client.post("/v1/tasks", json={**DROP_TASK, "record_video": True})).json()["id"]
            plain = (await client.post("/v1/tasks", json=DROP_TASK)).json()["id"]
            async with asyncio.timeout(120):
                while (await client.get(f"/v1/tasks/{filmed}")).json()["status"] in ("queued", "running"):
                    await asyncio.sleep(0.05)
                while (await client.get(f"/v1/tasks/{plain}")).json()["status"] in ("queued", "running"):
                    await asyncio.sleep(0.05)
            exec_time_s = (await client.get(f"/v1/tasks/{filmed}")).json()["result"]["exec_time_s"]
            video = await client.get(f"/v1/tasks/{filmed}/video")
            missing = await client.get(f"/v1/tasks/{plain}/video")
            unknown = await client.get("/v1/tasks/nope/video")
    assert video.status_code == 200 and video.headers["content-type"] == "video/mp4"
    path = tmp_path / "film.mp4"
    path.write_bytes(video.content)
    frames = _frames(path)
    assert abs(len(frames) - exec_time_s * 5) <= 1  # real speed: 7.5 s of sim time at 5 fps
    borders = [_border(f) for f in frames]
    # The drop at 1.45 s: frames bordered green before the violation, red when it is raised.
    green = [np.abs(b - GREEN).sum() < 120 for b in borders]
    red = [np.abs(b - RED).sum() < 120 for b in borders]
    assert any(green) and any(red)
    # From the first detector tick on, every frame carries the latest verdict.
    bordered = [g or r for g, r in zip(green, red)]
    first = bordered.index(True)
    assert first < len(frames) // 4 and all(bordered[first:])
    assert missing.status_code == 404 and "record_video" in missing.json()["detail"]
    assert unknown.status_code == 404


def test_cli_video_rejects_a_bad_suffix_before_running():
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["run", "--task", "pick_place", "--detector-mode", "oracle", "--video", "episode.avi"])
    with pytest.raises(SystemExit, match=r"\.mp4 or \.gif"):
        args.func(args)


def test_the_films_retention_limit_deletes_the_oldest(tmp_path):
    from orchestrator.films import prune_videos

    films = []
    for i in range(5):
        path = tmp_path / f"task{i}.mp4"
        path.write_bytes(b"\0" * 300_000)
        os.utime(path, (1_000_000 + i, 1_000_000 + i))  # task0 is the oldest
        films.append(path)
    (tmp_path / "notes.txt").write_text("not a film")
    assert prune_videos(tmp_path, max_files=3, max_mb=100, keep=films[-1]) == films[:2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt", "task2.mp4", "task3.mp4", "task4.mp4"]
    assert prune_videos(tmp_path, max_files=3, max_mb=0.5, keep=films[-1]) == films[2:4]  # 0.3 MB fits, 0.6 not
    newest_alone = prune_videos(tmp_path, max_files=1, max_mb=0.1, keep=films[-1])
    assert newest_alone == [] and films[-1].exists()  # the film just written is kept even beyond the limit


@pytest.mark.slow
async def test_the_orchestrator_keeps_at_most_video_max_files_films(tmp_path):
    settings = OrchestratorSettings(
        db_path=str(tmp_path / "tasks.sqlite3"), video_dir=str(tmp_path / "videos"), video_max_files=1
    )
    async with open_stack(settings, include=needed_services("oracle")) as services:
        app = create_app(settings, services=lambda request: services)
        async with running_app(app) as client:
            ids = []
            for _ in range(2):
                ids.append((await client.post("/v1/tasks", json={**DROP_TASK, "record_video": True})).json()["id"])
                async with asyncio.timeout(120):
                    while (await client.get(f"/v1/tasks/{ids[-1]}")).json()["status"] in ("queued", "running"):
                        await asyncio.sleep(0.05)
            first, second = [await client.get(f"/v1/tasks/{i}/video") for i in ids]
    assert second.status_code == 200
    assert first.status_code == 404 and "retention" in first.json()["detail"]
    assert [p.name for p in (tmp_path / "videos").iterdir()] == [f"{ids[1]}.mp4"]
