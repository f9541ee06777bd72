"""The dataset on disk: ``frames/<split>/*.jpg`` and one JSONL file per split.

    <root>/meta.json                 how it was collected (command, seeds, scenes, counts)
    <root>/<split>.jsonl             one labelled question per line (split: train, val, test, unseen)
    <root>/frames/<split>/<episode>_<tick>.jpg

A row says which frame, which constraint text (phrasing varied), the question asked of the VLM
and the ground truth from the sim's checker. Positive = the constraint is satisfied (C.3).
"""

import json
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

SPLITS = ("train", "val", "test", "unseen")


@dataclass(frozen=True)
class LabelledRow:
    frame: str  # path relative to the dataset root
    split: str
    scene: str
    task: str  # task family (Tables 4 and 9 report per family)
    episode: str
    sim_time_s: float
    constraint: str  # as a planner would write it, e.g. "red block on blue block"
    question: str  # "Question: Is the red block on the blue block? Answer:"
    predicate: str  # "on(red block, blue block)" (positive form)
    negated: bool
    answer_yes: bool  # ground truth of the positive question
    satisfied: bool  # ground truth of the constraint: answer_yes != negated

    @classmethod
    def from_json(cls, line: str) -> "LabelledRow":
        return cls(**json.loads(line))

    def to_json(self) -> str:
        return json.dumps(asdict(self), separators=(",", ":"))


def split_path(root: Path, split: str) -> Path:
    return root / f"{split}.jsonl"


def has_split(root: Path, split: str) -> bool:
    return split_path(root, split).is_file()


def read_split(root: Path, split: str) -> list[LabelledRow]:
    path = split_path(root, split)
    if not path.is_file():
        raise FileNotFoundError(f"split {split!r} is not on disk under {root} (expected {path.name})")
    with path.open() as f:
        return [LabelledRow.from_json(line) for line in f if line.strip()]


def write_rows(root: Path, split: str, rows: Iterable[LabelledRow]) -> int:
    root.mkdir(parents=True, exist_ok=True)
    n = 0
    with split_path(root, split).open("w") as f:
        for row in rows:
            f.write(row.to_json() + "\n")
            n += 1
    return n


def load_frames(
    root: Path,
    rows: Iterable[LabelledRow],
    size: int | None = None,
    crop: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0),
    views: int = 1,
) -> dict[str, np.ndarray]:
    """Each distinct frame of the rows, decoded to RGB (and, given ``size``, cut into its views, cropped
    and resized to ``size``×``size``×(3·views), compact/image.py)."""
    import cv2

    from services.detector.compact.image import model_input

    frames: dict[str, np.ndarray] = {}
    for row in rows:
        if row.frame in frames:
            continue
        bgr = cv2.imread(str(root / row.frame), cv2.IMREAD_COLOR)
        if bgr is None:
            raise FileNotFoundError(f"frame {row.frame} of the dataset is missing or unreadable")
        rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
        frames[row.frame] = model_input(rgb, size, crop, views) if size is not None else rgb
    return frames


def iter_frames(rows: Iterable[LabelledRow]) -> Iterator[tuple[str, list[LabelledRow]]]:
    """Rows grouped by frame, in first-seen order (evaluation asks all of a frame's questions at once)."""
    groups: dict[str, list[LabelledRow]] = {}
    for row in rows:
        groups.setdefault(row.frame, []).append(row)
    yield from groups.items()
