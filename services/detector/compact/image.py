"""Frame → CompactNet input: crop to the region of interest, area-average to the model's size.

The crop is part of the trained model (saved in its config): the tabletop front camera's
workspace fills the middle of the frame, and cropping the wall and the empty near edge gives
the small blocks ~1.4× more pixels at the same input size.
"""

from collections.abc import Sequence

import cv2
import numpy as np
import torch

Crop = tuple[float, float, float, float]  # top, left, bottom, right as fractions of the frame
NO_CROP: Crop = (0.0, 0.0, 1.0, 1.0)


def model_input(rgb: np.ndarray, size: int, crop: Crop = NO_CROP) -> np.ndarray:
    """H×W×3 uint8 RGB → size×size×3 uint8."""
    if tuple(crop) != NO_CROP:
        h, w = rgb.shape[:2]
        top, left, bottom, right = crop
        rgb = rgb[round(top * h) : round(bottom * h), round(left * w) : round(right * w)]
    if rgb.shape[:2] != (size, size):
        rgb = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(rgb)


def frame_tensor(images: Sequence[np.ndarray], size: int, crop: Crop = NO_CROP) -> torch.Tensor:
    """Frames → [n, 3, size, size] floats in [0, 1]."""
    batch = np.stack([model_input(im, size, crop) for im in images])
    return torch.from_numpy(batch).permute(0, 3, 1, 2).float().div_(255.0)
