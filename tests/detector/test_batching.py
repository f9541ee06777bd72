"""Dynamic batching: several frames, each with its own questions, in one forward; the bounded queue."""

import asyncio
import json

import numpy as np
import pytest

from services.common.testing import running_app
from services.detector.backends.compact import CompactDetector
from services.detector.config import DetectorSettings
from services.detector.frames import encode_frame
from services.detector.main import create_app
from services.detector.registry import REGISTRY
from tests.detector.tiny_vlm import save_tiny_blip2, save_tiny_blip_vqa, save_tiny_instructblip

QUESTIONS = [
    "Question: Is the robot holding the red block? Answer:",
    "Question: Is the red block on the blue block? Answer:",
    "Question: Is there any obstacle in the front? Answer:",
    "Question: Is the green block in the fixture? Answer:",
]
# Each frame asks its own questions, in its own number: what the batch must keep apart.
ASKED = [QUESTIONS[:3], QUESTIONS[1:3], QUESTIONS[1:], QUESTIONS]

BUILDERS = {
    "blip2-opt": ("blip2", lambda p: save_tiny_blip2(p, "opt")),
    "blip2-t5": ("blip2", lambda p: save_tiny_blip2(p, "t5")),
    "instructblip": ("instructblip", save_tiny_instructblip),
    "blip": ("blip", save_tiny_blip_vqa),
}


def frame(seed: int, shape=(48, 64, 3)) -> np.ndarray:
    return (np.random.default_rng(seed).random(shape) * 255).astype(np.uint8)


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    root = tmp_path_factory.mktemp("tiny_vlms_batching")
    return {key: (backend, builder(root / key)) for key, (backend, builder) in BUILDERS.items()}


def frames_of(shape) -> list[np.ndarray]:
    return [frame(0, shape), np.zeros(shape, np.uint8), np.full(shape, 255, np.uint8), frame(3, shape)]


def assert_batch_equals_one_by_one(det, frames):
    batched = det.answer_frames(list(zip(frames, ASKED)))
    alone = [det.answer(f, questions) for f, questions in zip(frames, ASKED)]
    assert [len(a) for a in batched] == [len(q) for q in ASKED]
    for got, want in zip(batched, alone):
        np.testing.assert_allclose(got, want, atol=1e-4)  # the questions' padding differs from one by one
    # Each question reads its own frame: the same batch in the other order (the same padding) gives
    # each frame the same answers, to float precision, although the frames answer differently.
    reordered = det.answer_frames(list(zip(frames, ASKED))[::-1])[::-1]
    for got, want in zip(reordered, batched):
        np.testing.assert_allclose(got, want, atol=1e-7, rtol=0)
    black, white = batched[1], batched[2][:2]  # the same two questions
    assert max(abs(b - w) for b, w in zip(black, white)) > 1e-6, "a black and a white frame get other answers"


@pytest.mark.parametrize("key", list(BUILDERS))
def test_blip_family_answers_several_frames_in_one_forward_as_one_by_one(checkpoints, key):
    backend, path = checkpoints[key]
    det = REGISTRY.resolve(backend)(DetectorSettings(backend=backend, model=str(path)))
    calls = []
    hook = det.model.vision_model.register_forward_hook(lambda m, i, o: calls.append(o.last_hidden_state.shape[0]))
    frames = frames_of((48, 64, 3))
    det.answer_frames(list(zip(frames, ASKED)))
    hook.remove()
    assert calls == [len(frames)], "one vision forward over the stacked frames"
    assert_batch_equals_one_by_one(det, frames)


def test_compact_answers_several_frames_in_one_forward_as_one_by_one(encoder):
    det = CompactDetector(DetectorSettings(backend="compact"), encoder=encoder)
    calls = []
    hook = det.model.backbone.register_forward_hook(lambda m, i, o: calls.append(o.shape[0]))
    frames = frames_of((224, 224, 3))
    det.answer_frames(list(zip(frames, ASKED)))
    hook.remove()
    assert calls == [len(frames)], "one image forward over the stacked frames"
    assert_batch_equals_one_by_one(det, frames)


def post(client, seed: int, constraints: list[str]):
    return client.post(
        "/v1/detect",
        files={"frame": ("f.png", encode_frame(frame(seed), "png"), "image/png")},
        data={"request": json.dumps({"constraints": constraints})},
    )


def metric(text: str, name: str) -> float:
    line = next(row for row in text.splitlines() if row.startswith(name))
    return float(line.rsplit(" ", 1)[1])


CONSTRAINTS = [
    ["The robot is holding red block"],
    ["red block is on blue block", "no obstacle in the front"],
    ["green block is in fixture", "The robot is not holding red block", "red block is on blue block"],
]


async def test_requests_arriving_together_share_a_forward_and_keep_their_own_answers(checkpoints):
    _, path = checkpoints["blip2-t5"]
    one_by_one = DetectorSettings(backend="blip2", model=str(path), max_batch=1)
    async with running_app(create_app(one_by_one)) as client:
        alone = [(await post(client, i, c)).json() for i, c in enumerate(CONSTRAINTS * 2)]
    batching = DetectorSettings(backend="blip2", model=str(path), batch_window_ms=200.0, max_batch=16)
    async with running_app(create_app(batching)) as client:
        together = await asyncio.gather(*(post(client, i, c) for i, c in enumerate(CONSTRAINTS * 2)))
        metrics = (await client.get("/metrics")).text
        ready = (await client.get("/readyz")).json()
    assert ready["frames_per_s"] > 0 and ready["max_batch"] == 16, "the throughput probe the orchestrator admits by"
    for response, want in zip(together, alone):
        assert response.status_code == 200, response.text
        got = response.json()
        assert [a["constraint"] for a in got["answers"]] == [a["constraint"] for a in want["answers"]]
        np.testing.assert_allclose([a["p_yes"] for a in got["answers"]], [a["p_yes"] for a in want["answers"]], 1e-4)
        assert got["latency_ms"] > 0
    forwards = metric(metrics, "doremi_detector_batch_frames_count")
    assert metric(metrics, "doremi_detector_batch_frames_sum") == len(together)
    assert forwards < len(together), "six requests within the window share forwards"
    assert metric(metrics, "doremi_detector_queue_depth") == 0


async def test_a_full_queue_refuses_with_503_and_retry_after(checkpoints):
    _, path = checkpoints["blip2-t5"]
    settings = DetectorSettings(backend="blip2", model=str(path), batch_window_ms=0.0, max_batch=1, max_queue=1)
    app = create_app(settings)
    async with running_app(app) as client:
        detector = app.state.detector
        async with detector.batcher.lock:  # the forward in progress: nothing leaves the queue meanwhile
            first = asyncio.ensure_future(post(client, 0, CONSTRAINTS[0]))
            while detector.batcher.depth or not detector.batcher.busy:  # taken by the worker, waiting on the lock
                await asyncio.sleep(0.01)
            second = asyncio.ensure_future(post(client, 1, CONSTRAINTS[1]))
            while detector.batcher.depth < 1:
                await asyncio.sleep(0.01)
            refused = await post(client, 2, CONSTRAINTS[2])
        assert refused.status_code == 503, refused.text
        assert refused.headers["content-type"].startswith("application/problem+json")
        assert int(refused.headers["retry-after"]) >= 1
        body = refused.json()
        assert body["title"] == "Detector overloaded" and "max_queue=1" in body["detail"]
        assert (await first).status_code == 200 and (await second).status_code == 200
        metrics = (await client.get("/metrics")).text
    assert metric(metrics, "doremi_detector_refused_total") == 1


def test_batching_settings_are_checked():
    with pytest.raises(ValueError, match="max_batch"):
        DetectorSettings(max_batch=0)
    with pytest.raises(ValueError, match="batch_window_ms"):
        DetectorSettings(batch_window_ms=-1)
