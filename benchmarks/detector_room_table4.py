"""The paper's Table 4 for our room detector: TP/FN/FP/TN per room task before and after fine-tuning.

Before: the tabletop weights (v3, never trained on a room frame) answering room frames, as the
service does with ``DETECTOR_ALLOW_UNTRAINED_SCENE=true``; after: the room weights. Both on the
committed room split (verified by its checksums), each at its own operating point (the one saved
with its weights, chosen on its validation split). C.3's definitions: a positive is a frame where
the constraint holds, so TP = "holds" answered "holds", TN = a violation detected.

    .venv/bin/python benchmarks/detector_room_table4.py [--splits test,unseen] [--threads 1]
"""

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.common.threads import limit_threads  # noqa: E402
from services.detector.backends.compact import CompactDetector  # noqa: E402
from services.detector.compact.text import QuestionEncoder  # noqa: E402
from services.detector.config import DEFAULT_COMPACT_WEIGHTS, DEFAULT_SCENE_WEIGHTS, DetectorSettings  # noqa: E402
from services.detector.dataset.checksums import COMMITTED_SPLITS  # noqa: E402
from services.detector.training.evaluate import evaluate  # noqa: E402

TASKS = {"obstacle_avoidance": "Obstacle", "move_box": "Move box", "prepare_food": "Prepare food"}


def markdown(split: str, before: dict, after: dict) -> str:
    head = "| split " + split + " | before: TP | FN | FP | TN | TPR | TNR | after: TP | FN | FP | TN | TPR | TNR |"
    lines = [head, "| --- " * 13 + "|"]

    def cells(c: dict) -> str:
        rate = lambda v: f"{v:.3f}" if v is not None else "N/A"  # noqa: E731
        return f"{c['TP']} | {c['FN']} | {c['FP']} | {c['TN']} | {rate(c['TPR'])} | {rate(c['TNR'])}"

    for task, name in TASKS.items():
        lines.append(f"| {name} | {cells(before['per_task'][task])} | {cells(after['per_task'][task])} |")
    lines.append(f"| all | {cells(before)} | {cells(after)} |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=COMMITTED_SPLITS / "room")
    ap.add_argument("--before", type=Path, default=DEFAULT_COMPACT_WEIGHTS, help="default: the tabletop weights")
    ap.add_argument("--after", type=Path, default=Path(DEFAULT_SCENE_WEIGHTS["room"]), help="default: the room's")
    ap.add_argument("--splits", default="test")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    limit_threads(args.threads)
    encoder = QuestionEncoder()
    models = {
        name: CompactDetector(DetectorSettings(backend="compact", model=str(folder)), encoder=encoder)
        for name, folder in (("before", args.before), ("after", args.after))
    }
    out = {}
    for split in (s.strip() for s in args.splits.split(",") if s.strip()):
        reports = {name: evaluate(model, args.data, split) for name, model in models.items()}
        out[split] = {
            name: {
                "model": r["model"],
                "trained_scene": models[name].trained_scene,
                "violation_confidence": r["violation_confidence"],
                "checksums_verified": r["checksums_verified"],
                "per_task": r["per_task"],
                **{k: r[k] for k in ("TP", "FN", "FP", "TN", "TPR", "TNR")},
            }
            for name, r in reports.items()
        }
        print(markdown(split, reports["before"], reports["after"]), file=sys.stderr)
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
