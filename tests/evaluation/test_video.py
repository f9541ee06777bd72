"""Episode videos on synthetic frames: borders by verdict, captions, real speed, MP4 and GIF round trips."""

import math

import cv2
import numpy as np
import pytest
from PIL import Image

from orchestrator.films.render import (
    BORDER_PX,
    GREEN,
    MIN_WIDTH,
    RED,
    VideoFrame,
    annotate,
    caption_lines,
    decode_image,
    encode_video,
    real_time,
    write_video,
)


def grey_frame(value: int = 128, size: tuple[int, int] = (120, 160)) -> np.ndarray:
    return np.full((*size, 3), value, np.uint8)


def episode() -> list[VideoFrame]:
    return [
        VideoFrame(grey_frame(100), 0.0, "pick red block", ("robot is not holding red block",), "satisfied"),
        VideoFrame(grey_frame(120), 0.2, "place red block in fixture", ("robot is holding red block",), "satisfied"),
        VideoFrame(grey_frame(140), 0.4, "place red block in fixture", ("robot is holding red block",), None),
        VideoFrame(
            grey_frame(160),
            0.6,
            "place red block in fixture",
            ("robot is holding red block",),
            "violation",
            ("robot is holding red block",),
        ),
    ]


def test_border_colour_follows_verdict() -> None:
    frames = episode()
    green = annotate(frames[0])
    red = annotate(frames[3])
    plain = annotate(frames[2])
    assert tuple(green[2, green.shape[1] // 2]) == GREEN
    assert tuple(red[2, red.shape[1] // 2]) == RED
    assert tuple(plain[2, plain.shape[1] // 2]) == (140, 140, 140)
    # inside the border the picture is untouched
    assert tuple(green[BORDER_PX + 5, green.shape[1] // 2]) == (100, 100, 100)


def test_frame_is_scaled_and_captioned() -> None:
    out = annotate(episode()[0])
    assert out.shape[1] == MIN_WIDTH
    scaled_height = round(120 * MIN_WIDTH / 160)
    assert out.shape[0] > scaled_height
    caption = out[scaled_height:]
    assert caption.max() > 200  # text was drawn on the dark bar


def test_caption_names_skill_constraints_and_violation() -> None:
    text = " ".join(line for line, _ in caption_lines(episode()[3], MIN_WIDTH))
    assert "place red block in fixture" in text
    assert "robot is holding red block" in text
    assert "violated" in text
    assert any(colour == RED for _, colour in caption_lines(episode()[3], MIN_WIDTH))


def test_long_constraint_lists_wrap() -> None:
    many = tuple(f"block {i} is on block {i + 1}" for i in range(12))
    lines = caption_lines(VideoFrame(grey_frame(), 1.0, "pick a", many, "satisfied"), MIN_WIDTH)
    assert len(lines) > 3
    assert all(len(line) <= MIN_WIDTH // 8 for line, _ in lines)


def test_mp4_round_trip(tmp_path) -> None:
    path = write_video(episode(), tmp_path / "ep.mp4", fps=5)
    capture = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, frame = capture.read()
        if not ok:
            break
        frames.append(frame)
    capture.release()
    assert len(frames) == 3  # 0.6 s at 5 fps
    assert capture is not None and frames[0].shape[1] == MIN_WIDTH
    top_bgr = frames[2][3, frames[2].shape[1] // 2].astype(int)
    assert top_bgr[2] > 150 and top_bgr[1] < 100  # red border survives compression


def test_gif_round_trip(tmp_path) -> None:
    path = write_video(episode(), tmp_path / "ep.gif", fps=5)
    gif = Image.open(path)
    assert gif.n_frames == 3
    assert gif.info["duration"] == 200
    gif.seek(0)
    rgb = np.asarray(gif.convert("RGB"))
    assert tuple(rgb[2, rgb.shape[1] // 2]) == pytest.approx(GREEN, abs=8)


def test_jpeg_and_png_bytes_are_accepted() -> None:
    ok, jpeg = cv2.imencode(".jpg", grey_frame(90))
    ok2, png = cv2.imencode(".png", grey_frame(90))
    assert ok and ok2
    assert decode_image(jpeg.tobytes()).shape == (120, 160, 3)
    assert tuple(decode_image(png.tobytes())[0, 0]) == (90, 90, 90)
    data = encode_video([VideoFrame(jpeg.tobytes(), 0.0, "pick a", (), "satisfied")], "gif")
    assert data[:6] in (b"GIF87a", b"GIF89a")


def test_mixed_caption_heights_are_padded(tmp_path) -> None:
    frames = [
        VideoFrame(grey_frame(), 0.0, "pick a", (), None),
        VideoFrame(grey_frame(), 0.2, "pick a", tuple(f"constraint number {i}" for i in range(10)), "violation"),
        VideoFrame(grey_frame(), 0.4, "pick a", (), None),
    ]
    path = write_video(frames, tmp_path / "ep.gif")
    assert Image.open(path).n_frames == 2


@pytest.mark.parametrize(
    ("image", "message"),
    [
        (b"not an image", "neither JPEG nor PNG"),
        (np.zeros((4, 4, 3), np.float32), "uint8"),
        (np.zeros((4, 4, 5), np.uint8), "H×W×3"),
    ],
)
def test_bad_frames_fail_clearly(image, message) -> None:
    with pytest.raises(ValueError, match=message):
        decode_image(image)


def test_bad_path_and_empty_episode(tmp_path) -> None:
    with pytest.raises(ValueError, match=r"\.mp4 or \.gif"):
        write_video(episode(), tmp_path / "ep.avi")
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "ep.mp4")


def irregular_episode(span_s: float = 8.2) -> list[VideoFrame]:
    """Frames as an episode takes them: detector ticks every 0.2 s, success checks and step
    boundaries in between (several at one instant), one violation between two sample points."""
    times = sorted({round(0.2 * i, 3) for i in range(round(span_s / 0.2) + 1)} | {1.3, 4.05, 4.1, 6.33})
    frames = [VideoFrame(grey_frame(i % 200), t, "pick a", ("a",), "satisfied", (), t) for i, t in enumerate(times)]
    frames.insert(times.index(4.05) + 1, VideoFrame(grey_frame(), 4.05, "pick a", ("a",), "violation", ("a",), 4.05))
    return frames


def test_a_film_lasts_as_long_as_its_episode() -> None:
    frames = irregular_episode(8.2)
    assert len(frames) > 8.2 * 5  # more frames taken than a real-speed film shows
    for fps in (5, 10, 2.5):
        shown = real_time(frames, fps)
        assert len(shown) == math.ceil(round(8.2 * fps, 6))  # 41, 82, 21 (the last 0.5 frame rounded up)
        # the k-th frame is the latest taken by the end of its interval (frames are at most 0.2 s
        # apart), or a violation taken in it
        for k, frame in enumerate(shown):
            earliest = k / fps if frame.verdict == "violation" else (k + 1) / fps - 0.2
            assert earliest - 1e-6 <= frame.time_s <= (k + 1) / fps + 1e-6
    assert real_time(frames[:1], 5) == frames[:1]


def test_a_violation_between_two_samples_is_shown() -> None:
    shown = real_time(irregular_episode(), 5)
    assert [f.time_s for f in shown if f.verdict == "violation"] == [4.05]


def test_the_written_film_plays_at_real_speed(tmp_path) -> None:
    path = write_video(irregular_episode(8.2), tmp_path / "ep.mp4", fps=5)
    capture = cv2.VideoCapture(str(path))
    count = 0
    while capture.read()[0]:
        count += 1
    assert capture.get(cv2.CAP_PROP_FPS) == 5
    assert count == 41  # 8.2 s × 5 fps: 8.2 s of film
    gif = Image.open(write_video(irregular_episode(8.2), tmp_path / "ep.gif", fps=5))
    assert gif.n_frames == 41 and gif.info["duration"] == 200


def test_the_caption_says_which_tick_the_verdict_is_from() -> None:
    frame = VideoFrame(grey_frame(), 2.0, "pick a", ("a",), "violation", ("a",), 1.7)
    text = " ".join(line for line, _ in caption_lines(frame, MIN_WIDTH))
    assert "tick t=1.7s violated: a" in text
    ok = VideoFrame(grey_frame(), 2.0, "pick a", ("a",), "satisfied", (), 1.9)
    assert ("tick t=1.9s all satisfied", GREEN) in caption_lines(ok, MIN_WIDTH)
