"""Frame → CompactNet input: crop to the region of interest, area-average to the model's size.

The crop is part of the trained model (saved in its config): the tabletop front camera's
workspace fills the middle of the frame, and cropping the wall and the empty near edge gives
the small blocks ~1.4× more pixels at the same input size.

A frame may hold several camera views side by side (the sim's camera 'front+wrist'): it is cut
into that many equal-width views, the crop applies to the first (the front camera's workspace),
and the views are stacked along the channels, 3 per view.
"""

from collections.abc import Sequence

import cv2
import numpy as np
import torch

Crop = tuple[float, float, float, float]  # top, left, bottom, right as fractions of the frame
NO_CROP: Crop = (0.0, 0.0, 1.0, 1.0)


class FrameShapeError(ValueError):
    """A frame that does not hold the views a model reads."""


def split_views(rgb: np.ndarray, views: int) -> list[np.ndarray]:
    """H×(views·H)×3 → views × H×H×3; a frame of another shape is refused."""
    h, w = rgb.shape[:2]
    if views == 1:
        return [rgb]
    if w != views * h:
        raise FrameShapeError(
            f"this model reads {views} camera views side by side (sim camera 'front+wrist'), "
            f"each square: expected a frame {views * h}×{h}, got {w}×{h}"
        )
    return [rgb[:, i * h : (i + 1) * h] for i in range(views)]


def _crop_resize(rgb: np.ndarray, size: int, crop: Crop) -> np.ndarray:
    if tuple(crop) != NO_CROP:
        h, w = rgb.shape[:2]
        top, left, bottom, right = crop
        rgb = rgb[round(top * h) : round(bottom * h), round(left * w) : round(right * w)]
    if rgb.shape[:2] != (size, size):
        rgb = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)
    return rgb


def model_input(rgb: np.ndarray, size: int, crop: Crop = NO_CROP, views: int = 1) -> np.ndarray:
    """H×W×3 uint8 RGB → size×size×(3·views) uint8."""
    parts = split_views(rgb, views)
    resized = [_crop_resize(view, size, crop if i == 0 else NO_CROP) for i, view in enumerate(parts)]
    return np.ascontiguousarray(resized[0] if views == 1 else np.concatenate(resized, axis=2))


def frame_tensor(images: Sequence[np.ndarray], size: int, crop: Crop = NO_CROP, views: int = 1) -> torch.Tensor:
    """Frames → [n, 3·views, size, size] floats in [0, 1]."""
    batch = np.stack([model_input(im, size, crop, views) for im in images])
    return torch.from_numpy(batch).permute(0, 3, 1, 2).float().div_(255.0)
