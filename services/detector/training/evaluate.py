"""``doremi detector eval``: a backend over a dataset split, scored as in C.3 (Tables 4 and 9).

Every frame's questions go through one ``answer`` call, as the service batches them.
"""

import time
from collections import defaultdict
from pathlib import Path

from doremi.confusion import Confusion
from services.detector.backends.base import DetectorBackend
from services.detector.dataset.format import iter_frames, load_frames, read_split


def evaluate(backend: DetectorBackend, root: Path, split: str, threshold: float = 0.5) -> dict:
    rows = read_split(root, split)
    frames = load_frames(root, rows)
    overall, by_task, by_predicate = Confusion(), defaultdict(Confusion), defaultdict(Confusion)
    start = time.perf_counter()
    for frame, group in iter_frames(rows):
        p_yes = backend.answer(frames[frame], [r.question for r in group])
        for row, p in zip(group, p_yes, strict=True):
            predicted = (p >= threshold) != row.negated  # satisfied_from_answer
            overall.add(predicted, row.satisfied)
            by_task[row.task].add(predicted, row.satisfied)
            by_predicate[row.predicate.split("(")[0]].add(predicted, row.satisfied)
    elapsed = time.perf_counter() - start
    return {
        "split": split,
        "backend": backend.name,
        "model": backend.model_id,
        "threshold": threshold,
        "frames": len(frames),
        **overall.as_dict(),
        "per_task": {task: c.as_dict() for task, c in sorted(by_task.items())},
        "per_predicate": {name: c.as_dict() for name, c in sorted(by_predicate.items())},
        "seconds_per_frame": round(elapsed / max(1, len(frames)), 5),
    }
