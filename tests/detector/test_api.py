"""The detector over HTTP (in process): the multipart contract and every kind of bad input."""

import json

import numpy as np
import pytest

from services.common.testing import running_app
from services.detector.config import DetectorSettings
from services.detector.frames import encode_frame
from services.detector.main import create_app
from tests.detector.tiny_vlm import save_tiny_blip2

FRAME = encode_frame((np.random.default_rng(0).random((40, 40, 3)) * 255).astype(np.uint8), "jpeg")


@pytest.fixture(scope="module")
def tiny_blip2(tmp_path_factory):
    return save_tiny_blip2(tmp_path_factory.mktemp("api") / "blip2", "t5")


@pytest.fixture
async def client(tiny_blip2):
    settings = DetectorSettings(backend="blip2", model=str(tiny_blip2), max_frame_bytes=64 * 1024, max_constraints=4)
    async with running_app(create_app(settings)) as c:
        yield c


def post(client, path, frame=FRAME, request=None, filename="frame.jpg", content_type="image/jpeg"):
    files = {} if frame is None else {"frame": (filename, frame, content_type)}
    data = {} if request is None else {"request": request if isinstance(request, str) else json.dumps(request)}
    return client.post(path, files=files, data=data)


def assert_problem(response, status, field):
    assert response.status_code == status, response.text
    assert response.headers["content-type"].startswith("application/problem+json")
    body = response.json()
    assert body["status"] == status and body["title"]
    fields = [e["field"] for e in body["errors"]]
    assert any(f == field or f.endswith(field) for f in fields), fields
    return body


async def test_detect_answers_each_constraint_with_its_question_and_negation(client):
    constraints = ["The robot is holding red block", "The robot is not holding green block", "no obstacle in the front"]
    r = await post(client, "/v1/detect", request={"constraints": constraints})
    assert r.status_code == 200, r.text
    body = r.json()
    assert body["backend"] == "blip2" and body["model"].endswith("blip2") and body["latency_ms"] > 0
    answers = body["answers"]
    assert [a["constraint"] for a in answers] == constraints
    assert answers[0]["question"] == "Question: Is the robot holding the red block? Answer:"
    assert answers[1]["question"] == "Question: Is the robot holding the green block? Answer:"
    assert answers[2]["question"] == "Question: Is there any obstacle in the front? Answer:"
    assert [a["negated"] for a in answers] == [False, True, True]
    for a in answers:
        assert a["answer"] == ("yes" if a["p_yes"] >= 0.5 else "no")
        assert a["satisfied"] == ((a["answer"] == "yes") != a["negated"])


async def test_png_frames_are_accepted(client):
    png = encode_frame(np.zeros((30, 50, 3), np.uint8), "png")
    r = await post(
        client, "/v1/detect", frame=png, request={"constraints": ["red block on blue block"]}, content_type="image/png"
    )
    assert r.status_code == 200, r.text


async def test_describe_answers_with_a_caption(client):
    r = await post(client, "/v1/describe", request={"objects": ["red block"]})
    assert r.status_code == 200, r.text
    assert isinstance(r.json()["description"], str) and r.json()["backend"] == "blip2"
    assert (await post(client, "/v1/describe")).status_code == 200  # the request part is optional


@pytest.mark.parametrize(
    "frame,status",
    [(b"", 422), (b"this is not an image at all", 415), (b"\xff\xd8\xff\xe0" + b"\x00" * 64, 422), (FRAME[:40], 422)],
    ids=["zero-bytes", "not-an-image", "jpeg-header-only", "truncated-jpeg"],
)
async def test_bad_frames_get_a_problem_naming_the_frame(client, frame, status):
    r = await post(client, "/v1/detect", frame=frame, request={"constraints": ["the robot is holding red block"]})
    assert_problem(r, status, "frame")


async def test_an_oversized_frame_gets_413(client):
    big = FRAME + b"\x00" * (64 * 1024)
    r = await post(client, "/v1/detect", frame=big, request={"constraints": ["the robot is holding red block"]})
    body = assert_problem(r, 413, "frame")
    assert "max_frame_bytes" in body["detail"]


async def test_a_frame_with_too_many_pixels_gets_413(tiny_blip2):
    settings = DetectorSettings(backend="blip2", model=str(tiny_blip2), max_frame_pixels=32 * 32)
    async with running_app(create_app(settings)) as c:
        r = await post(c, "/v1/detect", request={"constraints": ["the robot is holding red block"]})
    assert_problem(r, 413, "frame")


async def test_missing_parts_are_named(client):
    assert_problem(await post(client, "/v1/detect", frame=None, request={"constraints": ["x on y"]}), 422, "frame")
    assert_problem(await post(client, "/v1/detect", request=None), 422, "request")


@pytest.mark.parametrize(
    "request_body,field",
    [
        ({"constraints": []}, "request.constraints"),
        ({"constraints": ["the robot is holding red block"] * 5}, "request.constraints"),  # max_constraints=4
        ({"constraints": ["the robot is holding red block"] * 40}, "request.constraints"),  # schema maximum
        ({"constraints": ["the robot is holding red block", "dance a little"]}, "request.constraints[1]"),
        ({"constraints": ["red block on " + "blue " * 100 + "block"]}, "request.constraints[0]"),
        ({"constraints": ["the robot is holding red block"], "colour": "red"}, "request.colour"),
        ({"constraints": ["the robot is holding red block"], "scene": "kitchen"}, "request.scene"),
        ("{not json", "request"),
    ],
    ids=[
        "empty",
        "over-setting",
        "over-schema",
        "unparsable",
        "overlong-text",
        "unknown-field",
        "bad-scene",
        "not-json",
    ],
)
async def test_bad_constraint_lists_get_a_problem_naming_the_field(client, request_body, field):
    assert_problem(await post(client, "/v1/detect", request=request_body), 422, field)


async def test_not_ready_until_loaded_and_metrics_exported(tiny_blip2):
    app = create_app(DetectorSettings(backend="blip2", model=str(tiny_blip2)))
    async with running_app(app, wait_ready=False) as c:
        if not app.state.ready:
            r = await post(c, "/v1/detect", request={"constraints": ["x on y"]})
            assert r.status_code == 503
        await app.state.load_task
        assert (await c.get("/readyz")).json()["backend"] == "blip2"
        await post(c, "/v1/detect", request={"constraints": ["red block on blue block"]})
        metrics = (await c.get("/metrics")).text
        assert 'route="/v1/detect"' in metrics


def test_settings_fail_fast_on_inconsistent_values(tmp_path):
    with pytest.raises(ValueError, match="is not a detector backend; valid: "):
        DetectorSettings(backend="clip")
    with pytest.raises(ValueError, match="lora_adapter"):
        DetectorSettings(backend="compact", lora_adapter=tmp_path)
    with pytest.raises(ValueError, match="float16"):
        DetectorSettings(backend="blip2", dtype="float16", device="cpu")
    with pytest.raises(ValueError, match="max_constraints"):
        DetectorSettings(max_constraints=33)


async def test_a_small_png_declaring_4096_squared_pixels_is_refused_from_its_header(client, monkeypatch):
    import cv2

    bomb = cv2.imencode(".png", np.zeros((4096, 4096), np.uint8), [cv2.IMWRITE_PNG_COMPRESSION, 9])[1].tobytes()
    assert len(bomb) < 64 * 1024  # a few KB that would expand to 16.8 Mpx
    decoded = []
    monkeypatch.setattr(cv2, "imdecode", lambda *a: decoded.append(a))
    body = assert_problem(
        await post(
            client,
            "/v1/detect",
            frame=bomb,
            request={"constraints": ["the robot is holding red block"]},
            filename="frame.png",
            content_type="image/png",
        ),
        413,
        "frame",
    )
    assert "4096x4096" in body["detail"] and "max_frame_pixels=4194304" in body["detail"]
    assert decoded == []  # refused before any decoding


async def test_healthz_is_answered_while_a_frame_decodes(client, monkeypatch):
    import asyncio
    import threading

    import cv2

    from services.detector import frames

    started, release = threading.Event(), threading.Event()
    real = frames.cv2.imdecode

    def held_decode(*args):
        started.set()
        release.wait(60)  # if decoding ran on the event loop, nothing else could run until this times out
        return real(*args)

    monkeypatch.setattr(cv2, "imdecode", held_decode)
    detect = asyncio.ensure_future(
        post(client, "/v1/detect", request={"constraints": ["the robot is holding red block"]})
    )
    try:
        assert await asyncio.to_thread(started.wait, 60)
        health = await client.get("/healthz")
        assert health.status_code == 200
        assert not detect.done()  # answered while the decode is still held
    finally:
        release.set()
    assert (await detect).status_code == 200
