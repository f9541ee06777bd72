"""TPR and TNR of a compact detector at a range of operating points, per split, from one scoring pass.

A constraint counts as violated when P(violated) >= c (services/detector/operating_point.py).
The point the weights run at is chosen on val (``doremi detector calibrate``); this shows what
the other splits would have given at each c, to report beside it, never to choose by.

    .venv/bin/python benchmarks/detector_operating_points.py [--data services/detector/splits/tabletop] \
        [--model services/detector/weights] [--splits val,test,unseen] \
        [--points 0.5,0.6,0.7,0.8,0.87,0.9,0.95]
"""

import argparse
import json
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from services.detector.backends.compact import CompactDetector  # noqa: E402
from services.detector.config import DEFAULT_COMPACT_WEIGHTS, DetectorSettings  # noqa: E402
from services.detector.operating_point import confusion_at  # noqa: E402
from services.detector.training.evaluate import labelled, score_split  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT / "services" / "detector" / "splits" / "tabletop")
    ap.add_argument("--model", type=Path, default=DEFAULT_COMPACT_WEIGHTS)
    ap.add_argument("--splits", default="val,test,unseen")
    ap.add_argument("--points", default="0.5,0.6,0.7,0.8,0.87,0.9,0.95")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    detector = CompactDetector(DetectorSettings(backend="compact", model=str(args.model)))
    points = [float(p) for p in args.points.split(",")]
    splits = [s.strip() for s in args.splits.split(",") if s.strip()]
    scores = {split: labelled(score_split(detector, args.data, split)[0]) for split in splits}
    rows = []
    for c in points:
        row = {"violation_confidence": c}
        for split in splits:
            confusion = confusion_at(scores[split], c)
            row[split] = {
                "TPR": round(confusion.tpr, 4),
                "TNR": round(confusion.tnr, 4),
                "FP": confusion.fp,
                "FN": confusion.fn,
            }
        rows.append(row)
    print(
        json.dumps({"model": detector.model_id, "saved_point": detector.violation_confidence, "points": rows}, indent=2)
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
