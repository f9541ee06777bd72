"""Episode videos: the third-person view, the frames the detector saw bordered green (all
constraints satisfied) or red (a violation), as in the paper's Figures 11-12, captioned with the
sim time, the running skill and the monitored constraints.

Frames come as RGB arrays or JPEG/PNG bytes (the wire format of the sim), each stamped with its
sim time; the film plays them at real speed (:func:`real_time`). Output is MP4 (OpenCV's ``mp4v``)
or GIF (Pillow), chosen by the file suffix.
"""

import bisect
import math
import tempfile
import textwrap
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import cv2
import numpy as np
from PIL import Image

Verdict = Literal["satisfied", "violation"]
VideoFormat = Literal["mp4", "gif"]

GREEN = (40, 190, 60)
RED = (220, 40, 40)
CAPTION_BG = (20, 20, 20)
CAPTION_FG = (235, 235, 235)
MIN_WIDTH = 448
BORDER_PX = 10
_FONT = cv2.FONT_HERSHEY_SIMPLEX
_FONT_SCALE = 0.45
_LINE_PX = 18


@dataclass(frozen=True)
class VideoFrame:
    """One recorded frame and what was going on when it was taken.

    ``verdict`` is that of the latest detector tick (None before the first: no border), taken at
    ``verdict_time_s``; ``violated`` names the constraints answered "no" on a violation frame.
    """

    image: np.ndarray | bytes
    time_s: float
    skill: str | None = None
    constraints: Sequence[str] = ()
    verdict: Verdict | None = None
    violated: Sequence[str] = field(default_factory=tuple)
    verdict_time_s: float | None = None  # sim time of the tick the verdict is from


def decode_image(image: np.ndarray | bytes) -> np.ndarray:
    """RGB uint8 H×W×3 from an array (grey or RGBA accepted) or JPEG/PNG bytes."""
    if isinstance(image, (bytes, bytearray, memoryview)):
        decoded = cv2.imdecode(np.frombuffer(image, np.uint8), cv2.IMREAD_COLOR)
        if decoded is None:
            raise ValueError("frame bytes are neither JPEG nor PNG")
        return cv2.cvtColor(decoded, cv2.COLOR_BGR2RGB)
    array = np.asarray(image)
    if array.ndim == 2:
        array = np.stack([array] * 3, axis=-1)
    if array.ndim != 3 or array.shape[2] not in (3, 4):
        raise ValueError(f"frame must be H×W×3 RGB, got shape {array.shape}")
    if array.dtype != np.uint8:
        raise ValueError(f"frame must be uint8, got {array.dtype}")
    return np.ascontiguousarray(array[:, :, :3])


def caption_lines(frame: VideoFrame, width_px: int) -> list[tuple[str, tuple[int, int, int]]]:
    chars = max(20, width_px // 8)
    lines: list[tuple[str, tuple[int, int, int]]] = []
    head = f"t={frame.time_s:5.1f}s  skill: {frame.skill or '-'}"
    lines += [(text, CAPTION_FG) for text in textwrap.wrap(head, chars)]
    constraints = "constraints: " + (", ".join(frame.constraints) if frame.constraints else "-")
    lines += [(text, CAPTION_FG) for text in textwrap.wrap(constraints, chars)]
    tick = "" if frame.verdict_time_s is None else f"tick t={frame.verdict_time_s:.1f}s "
    if frame.verdict == "violation":
        violated = f"{tick}violated: " + (", ".join(frame.violated) if frame.violated else "constraint")
        lines += [(text, RED) for text in textwrap.wrap(violated, chars)]
    elif frame.verdict == "satisfied":
        lines += [(text, GREEN) for text in textwrap.wrap(f"{tick}all satisfied", chars)]
    return lines


def annotate(frame: VideoFrame, width: int | None = None) -> np.ndarray:
    """The frame scaled to ``width`` (at least MIN_WIDTH), bordered by verdict, caption below."""
    image = decode_image(frame.image)
    target_width = width or max(MIN_WIDTH, image.shape[1])
    scale = target_width / image.shape[1]
    image = cv2.resize(image, (target_width, round(image.shape[0] * scale)), interpolation=cv2.INTER_NEAREST)
    if frame.verdict is not None:
        colour = GREEN if frame.verdict == "satisfied" else RED
        cv2.rectangle(image, (0, 0), (image.shape[1] - 1, image.shape[0] - 1), colour, BORDER_PX * 2)
    lines = caption_lines(frame, target_width)
    caption = np.full((_LINE_PX * len(lines) + 8, target_width, 3), CAPTION_BG, np.uint8)
    for i, (text, colour) in enumerate(lines):
        cv2.putText(caption, text, (6, _LINE_PX * (i + 1)), _FONT, _FONT_SCALE, colour, 1, cv2.LINE_AA)
    return np.vstack([image, caption])


def render(frames: Iterable[VideoFrame]) -> list[np.ndarray]:
    """Annotated frames, padded to one common size (captions may differ in line count)."""
    annotated: list[np.ndarray] = []
    width: int | None = None
    for frame in frames:
        image = annotate(frame, width)
        width = image.shape[1]
        annotated.append(image)
    if not annotated:
        raise ValueError("no frames to render")
    height = max(image.shape[0] for image in annotated)
    return [np.pad(image, ((0, height - image.shape[0]), (0, 0), (0, 0))) for image in annotated]


def video_format(path: str | Path) -> VideoFormat:
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in ("mp4", "gif"):
        raise ValueError(f"video path must end in .mp4 or .gif, got {str(path)!r}")
    return suffix  # type: ignore[return-value]


def real_time(frames: Sequence[VideoFrame], fps: float) -> list[VideoFrame]:
    """The film's frames at real speed: ceil(span × fps) of them (at least one) for the sim time
    ``span`` from the first frame to the last, the k-th on screen for (t0 + k/fps, t0 + (k+1)/fps].
    Each shows the latest frame taken by the end of its interval, or the latest violation frame
    in the interval where there is one, so a violation is never skipped. Frames come in sim-time order."""
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    if not frames:
        return []
    times = [frame.time_s for frame in frames]
    start = times[0]
    count = max(1, math.ceil((times[-1] - start) * fps - 1e-6))
    shown: list[VideoFrame] = []
    first = 0  # the first frame of the current interval
    for k in range(count):
        last = bisect.bisect_right(times, start + (k + 1) / fps + 1e-9) - 1
        violations = [i for i in range(first, last + 1) if frames[i].verdict == "violation"]
        shown.append(frames[violations[-1] if violations else last])
        first = max(first, last + 1)
    return shown


def write_video(frames: Sequence[VideoFrame], path: str | Path, fps: float = 5.0) -> Path:
    """Write the annotated episode to ``path`` (.mp4 or .gif) at real speed, ``fps`` frames per
    second of sim time; the default 5 fps is one frame per detector period Δt = 0.2 s."""
    path = Path(path)
    fmt = video_format(path)
    images = render(real_time(list(frames), fps))
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "gif":
        _write_gif(images, path, fps)
    else:
        _write_mp4(images, path, fps)
    return path


def encode_video(frames: Sequence[VideoFrame], fmt: VideoFormat = "mp4", fps: float = 5.0) -> bytes:
    """The video as bytes, for ``GET /v1/tasks/{id}/video``."""
    with tempfile.TemporaryDirectory() as folder:
        path = write_video(frames, Path(folder) / f"episode.{fmt}", fps)
        return path.read_bytes()


def _write_mp4(images: list[np.ndarray], path: Path, fps: float) -> None:
    height, width = images[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    if not writer.isOpened():
        raise RuntimeError(f"OpenCV cannot open an mp4v writer for {path}")
    try:
        for image in images:
            writer.write(cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()


def _write_gif(images: list[np.ndarray], path: Path, fps: float) -> None:
    pictures = [Image.fromarray(image) for image in images]
    pictures[0].save(path, save_all=True, append_images=pictures[1:], duration=round(1000 / fps), loop=0)


MIME_TYPES: dict[VideoFormat, str] = {"mp4": "video/mp4", "gif": "image/gif"}
