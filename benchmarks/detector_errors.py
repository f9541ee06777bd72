"""Where a detector's errors are: by the distance of each question's frame to a change of its answer.

Labels flip between two frames when a block leaves the suction cup or lands; questions asked
near such a change are ambiguous by construction. This splits a split's errors into those near
a change and those far from one, and lists the far ones (the model's real mistakes).

    .venv/bin/python benchmarks/detector_errors.py [--data services/detector/splits/tabletop] [--split test] \
        [--model services/detector/weights]
"""

import argparse
import collections
import json
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.detector.backends.compact import CompactDetector  # noqa: E402
from services.detector.config import DEFAULT_COMPACT_WEIGHTS, DetectorSettings  # noqa: E402
from services.detector.dataset.format import iter_frames, load_frames, read_split  # noqa: E402
from services.detector.operating_point import effective, is_violated  # noqa: E402

BUCKETS = ((0.21, "≤ 0.2 s"), (0.61, "≤ 0.6 s"), (float("inf"), "> 0.6 s"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT / "services" / "detector" / "splits" / "tabletop")
    ap.add_argument("--split", default="test")
    ap.add_argument("--model", type=Path, default=DEFAULT_COMPACT_WEIGHTS)
    ap.add_argument(
        "--violation-confidence",
        type=float,
        default=None,
        help="P(violated) that counts as a violation (default: the model's operating point, else 0.5)",
    )
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--list", type=int, default=20, help="far errors to list")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    detector = CompactDetector(DetectorSettings(backend="compact", model=str(args.model)))
    confidence = effective(args.violation_confidence, detector.violation_confidence)
    rows = read_split(args.data, args.split)
    frames = load_frames(args.data, rows)
    answers = collections.defaultdict(dict)  # (episode, predicate) → {sim time: answer}
    for r in rows:
        answers[(r.episode, r.predicate)][r.sim_time_s] = r.answer_yes
    totals, errors, far = collections.Counter(), collections.Counter(), []
    for frame, group in iter_frames(rows):
        for r, p in zip(group, detector.answer(frames[frame], [r.question for r in group]), strict=True):
            timeline = answers[(r.episode, r.predicate)]
            distance = min(
                (abs(t - r.sim_time_s) for t, a in timeline.items() if a != r.answer_yes), default=float("inf")
            )
            bucket = next(name for limit, name in BUCKETS if distance <= limit)
            totals[bucket] += 1
            if is_violated(p, r.negated, confidence) == r.satisfied:
                errors[bucket] += 1
                if bucket == BUCKETS[-1][1]:
                    far.append(
                        {"frame": r.frame, "predicate": r.predicate, "answer_yes": r.answer_yes, "p_yes": round(p, 3)}
                    )
    report = {
        "split": args.split,
        "model": detector.model_id,
        "violation_confidence": confidence,
        "by_distance_to_an_answer_change": {
            name: {"errors": errors[name], "questions": totals[name]} for _, name in BUCKETS
        },
        "far_errors": far[: args.list],
    }
    print(json.dumps(report, indent=2, ensure_ascii=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
