"""Detector throughput on one CPU core by batch size: frames per second of one batched forward.

The committed compact detector in this process, pinned to one core with one torch thread, answers
batches of 1, 4 and 16 real tabletop frames (``sim_frames.py``), each with the three constraints of
a stacking step, through ``answer_frames`` (preprocess: crop, resize, cached question embeddings;
one forward; postprocess) — the work one batched ``/v1/detect`` forward does, without HTTP or JPEG.
The batch sizes take turns, one forward each, so a shared machine's changing load falls on all alike.

    .venv/bin/python benchmarks/detector_batching.py [--batches 1,4,16] [--seconds 10] [--core 0]
"""

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batches", default="1,4,16")
    parser.add_argument("--seconds", type=float, default=10.0, help="seconds of forwards per batch size (at least 5)")
    parser.add_argument("--core", type=int, default=0)
    args = parser.parse_args()
    os.sched_setaffinity(0, {args.core})
    from services.common.threads import limit_threads

    limit_threads(1)
    from benchmarks.sim_frames import stacking_frames
    from language import parse_constraint, question_for
    from services.detector.backends.compact import CompactDetector
    from services.detector.config import DetectorSettings

    batches = [int(b) for b in args.batches.split(",")]
    frames = [(rgb, [question_for(parse_constraint(c).positive()) for c in cs]) for rgb, cs in stacking_frames(16)]
    detector = CompactDetector(DetectorSettings())
    work = {batch: [frames[i % len(frames)] for i in range(batch)] for batch in batches}
    for batch in batches:
        detector.answer_frames(work[batch])  # warm-up (and the embeddings cached)
    # Batch sizes interleaved round by round, so a shared machine's changing load falls on all alike.
    times: dict[int, list[float]] = {batch: [] for batch in batches}
    started = time.perf_counter()
    while time.perf_counter() - started < args.seconds * len(batches) or len(times[batches[-1]]) < 5:
        for batch in batches:
            t = time.perf_counter()
            detector.answer_frames(work[batch])
            times[batch].append(time.perf_counter() - t)
    rows = []
    for batch in batches:
        median = statistics.median(times[batch])
        rows.append(
            {
                "batch": batch,
                "forwards": len(times[batch]),
                "forward_ms_p50": round(median * 1000, 2),
                "per_frame_ms_p50": round(median * 1000 / batch, 2),
                "frames_per_s": round(batch / median, 1),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    load = os.getloadavg()
    print(
        json.dumps(
            {
                "model": detector.model_id,
                "core": args.core,
                "machine": f"{platform.machine()}, {os.cpu_count()} cores",
                "load_average_1m": round(load[0], 2),
                "rows": rows,
            }
        )
    )


if __name__ == "__main__":
    main()
