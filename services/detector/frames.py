"""Frame bytes → RGB array, refusing what is not a JPEG or PNG image with a problem naming 'frame'."""

import cv2
import numpy as np

from services.common.errors import ServiceError

_JPEG_MAGIC = b"\xff\xd8\xff"
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def decode_frame(data: bytes, *, max_bytes: int, max_pixels: int) -> np.ndarray:
    """JPEG or PNG bytes → H×W×3 uint8 RGB."""
    if not data:
        raise ServiceError.bad_field("frame", "empty file: expected JPEG or PNG bytes")
    if len(data) > max_bytes:
        raise ServiceError.bad_field(
            "frame", f"{len(data)} bytes exceeds max_frame_bytes={max_bytes}", status=413, title="Frame too large"
        )
    if not (data.startswith(_JPEG_MAGIC) or data.startswith(_PNG_MAGIC)):
        raise ServiceError.bad_field(
            "frame",
            "not a JPEG or PNG image (unrecognised file signature)",
            status=415,
            title="Unsupported frame format",
        )
    width, height = _declared_size(data)
    if width * height > max_pixels:
        raise ServiceError.bad_field(
            "frame",
            f"{width}x{height} pixels exceeds max_frame_pixels={max_pixels}",
            status=413,
            title="Frame too large",
        )
    bgr = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ServiceError.bad_field("frame", "corrupt JPEG or PNG data: the image could not be decoded")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def encode_frame(rgb: np.ndarray, fmt: str = "jpeg", quality: int = 90) -> bytes:
    """RGB array → JPEG or PNG bytes (tests, benchmarks, dataset writing)."""
    ext, params = (".png", []) if fmt == "png" else (".jpg", [cv2.IMWRITE_JPEG_QUALITY, quality])
    ok, buf = cv2.imencode(ext, cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR), params)
    if not ok:
        raise ValueError(f"could not encode a {rgb.shape} image as {fmt}")
    return buf.tobytes()


def _declared_size(data: bytes) -> tuple[int, int]:
    """Width and height from the header, read before decoding so a decompression bomb is never expanded."""
    if data.startswith(_PNG_MAGIC):
        if len(data) < 24:
            raise ServiceError.bad_field("frame", "truncated PNG header")
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    return _jpeg_size(data)


def _jpeg_size(data: bytes) -> tuple[int, int]:
    i = 2
    while i + 9 < len(data):
        if data[i] != 0xFF:
            i += 1
            continue
        marker = data[i + 1]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7 or marker == 0xFF:
            i += 1 if marker == 0xFF else 2
            continue
        length = int.from_bytes(data[i + 2 : i + 4], "big")
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):  # start of frame
            height = int.from_bytes(data[i + 5 : i + 7], "big")
            width = int.from_bytes(data[i + 7 : i + 9], "big")
            return width, height
        i += 2 + length
    raise ServiceError.bad_field("frame", "corrupt JPEG data: no frame header found")
