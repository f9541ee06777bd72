"""``doremi detector eval``: a backend over a dataset split, scored as in C.3 (Tables 4 and 9).

Every frame's questions go through one ``answer`` call, as the service batches them.
"""

import time
from collections import defaultdict
from pathlib import Path

from schemas.confusion import Confusion
from services.detector.backends.base import DetectorBackend
from services.detector.dataset.checksums import read_checksums, verify_split
from services.detector.dataset.format import LabelledRow, iter_frames, load_frames, read_split
from services.detector.operating_point import Scored, effective, is_violated


def score_split(backend: DetectorBackend, root: Path, split: str) -> tuple[list[tuple[LabelledRow, float]], int, float]:
    """(row, P('yes')) for every question of the split, its frame count and the seconds it took.

    A split whose checksums ``root`` records is verified first (dataset/checksums.py): a split that
    differs from them raises SplitMismatch rather than give a figure nobody else would get."""
    verify_split(root, split)
    rows = read_split(root, split)
    frames = load_frames(root, rows)
    scored: list[tuple[LabelledRow, float]] = []
    start = time.perf_counter()
    for frame, group in iter_frames(rows):
        scored += zip(group, backend.answer(frames[frame], [r.question for r in group]), strict=True)
    return scored, len(frames), time.perf_counter() - start


def labelled(scored: list[tuple[LabelledRow, float]]) -> list[Scored]:
    return [Scored(p, row.negated, row.satisfied) for row, p in scored]


def evaluate(backend: DetectorBackend, root: Path, split: str, violation_confidence: float | None = None) -> dict:
    """The split's confusion at ``violation_confidence`` (default: the model's operating point, else 0.5)."""
    violation_confidence = effective(violation_confidence, backend.violation_confidence)
    scored, n_frames, elapsed = score_split(backend, root, split)
    overall, by_task, by_predicate = Confusion(), defaultdict(Confusion), defaultdict(Confusion)
    for row, p in scored:
        predicted = not is_violated(p, row.negated, violation_confidence)
        overall.add(predicted, row.satisfied)
        by_task[row.task].add(predicted, row.satisfied)
        by_predicate[row.predicate.split("(")[0]].add(predicted, row.satisfied)
    return {
        "split": split,
        "data": str(root),
        "checksums_verified": split in read_checksums(root),
        "backend": backend.name,
        "model": backend.model_id,
        "violation_confidence": violation_confidence,
        "frames": n_frames,
        **overall.as_dict(),
        "per_task": {task: c.as_dict() for task, c in sorted(by_task.items())},
        "per_predicate": {name: c.as_dict() for name, c in sorted(by_predicate.items())},
        "seconds_per_frame": round(elapsed / max(1, n_frames), 5),
    }
