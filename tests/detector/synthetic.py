"""A synthetic labelled dataset on disk: coloured squares, 'held' ones up in the gripper band.

Small enough to train CompactNet in seconds, so the real dataset format, trainer, evaluator
and backend are exercised without the sim.
"""

from pathlib import Path

import cv2
import numpy as np

from language import Predicate, question_for
from services.detector.dataset.format import LabelledRow, write_rows

COLOURS = {"red": (220, 30, 30), "green": (30, 200, 40), "blue": (30, 60, 220)}


def synthetic_frame(rng: np.random.Generator, held: str | None, size: int = 64) -> np.ndarray:
    img = np.full((size, size, 3), 150, np.uint8)
    s = size // 6
    for name, rgb in COLOURS.items():
        if name == held:
            x, y = rng.integers(s, size - 2 * s), rng.integers(0, s)
        else:
            x, y = rng.integers(0, size - s), rng.integers(size // 2, size - s)
        img[y : y + s, x : x + s] = rgb
    return img


def write_synthetic_dataset(root: Path, frames_per_split: dict[str, int], seed: int = 0, views: int = 1) -> Path:
    """``views=2``: each frame is an uninformative view (no square held) beside the informative one,
    so a model can only answer from the second view."""
    rng = np.random.default_rng(seed)
    for split, n in frames_per_split.items():
        (root / "frames" / split).mkdir(parents=True, exist_ok=True)
        rows = []
        for i in range(n):
            held = [None, *COLOURS][i % 4]
            rel = f"frames/{split}/{i:05d}.png"
            frame = synthetic_frame(rng, held)
            if views == 2:
                frame = np.concatenate([synthetic_frame(rng, None), frame], axis=1)
            cv2.imwrite(str(root / rel), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
            for j, colour in enumerate(COLOURS):
                p = Predicate("holding", (f"{colour} block",))
                negated = (i + j) % 5 == 0
                yes = colour == held
                text = f"The robot is {'not ' if negated else ''}holding {colour} block"
                rows.append(
                    LabelledRow(
                        rel,
                        split,
                        "synthetic",
                        "pick_place" if i % 2 else "stack_in_order",
                        f"{split}{i}",
                        0.2 * i,
                        text,
                        question_for(p),
                        str(p),
                        negated,
                        yes,
                        yes != negated,
                    )
                )
        write_rows(root, split, rows)
    return root
