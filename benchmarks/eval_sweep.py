"""Sweep throughput: episodes per second of the in-process stack (fast clock) with 1 and 2 local
workers, and the per-episode wall time, on Table 1's pick-place p=0.3 and stack n=2 + p=0.1 rows.

    .venv/bin/python benchmarks/eval_sweep.py [--episodes 6] [--workers 1 2] [--detector-mode oracle]

Or summarise an existing run:  .venv/bin/python benchmarks/eval_sweep.py --results runs/table1
"""

import argparse
import os
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "osmesa")

from evaluation.report import load_results, records_of  # noqa: E402
from evaluation.runner import run_jobs  # noqa: E402
from evaluation.suites import get_suite, jobs  # noqa: E402

ROWS = {("Pick and place with random drop p", "p=0.3"), ("Stack in order with noise n, random drop p=0.1", "n=2")}


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def describe(label: str, walls: list[float], sims: list[float], elapsed: float) -> None:
    print(
        f"| {label} | {len(walls)} | {elapsed:.1f} | {len(walls) / elapsed:.2f} | {percentile(walls, 0.5):.2f} | "
        f"{percentile(walls, 0.9):.2f} | {percentile(walls, 0.99):.2f} | {sum(sims) / sum(walls):.1f} |"
    )


HEADER = (
    "| run | episodes | wall s | episodes/s | episode wall p50 s | p90 | p99 | sim s per wall s (per worker) |\n"
    "|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int, default=6, help="episodes per seed (1 seed) per cell")
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--detector-mode", default="oracle", choices=["oracle", "service"])
    parser.add_argument("--results", help="summarise this results.json (or folder) instead of running")
    args = parser.parse_args()
    print(HEADER)
    if args.results:
        document = load_results(args.results)
        records = [r for r in records_of(document) if r.result]
        describe(
            f"{document['suite']} ({document['workers']} workers)",
            [r.result["wall_time_s"] for r in records],
            [r.result["exec_time_s"] for r in records],
            document["wall_s"],
        )
        return
    suite = get_suite("table1")
    job_list = [
        j
        for j in jobs(suite, 1, args.episodes, extra_options={"detector": args.detector_mode})
        if (j.setting, j.level) in ROWS
    ]
    kwargs = {"planner_backend": "symbolic", **({"detector_backend": "none"} if args.detector_mode == "oracle" else {})}
    for workers in args.workers:
        started = time.perf_counter()
        records = run_jobs(job_list, workers=workers, factory="evaluation.engine:InProcessStack", factory_kwargs=kwargs)
        elapsed = time.perf_counter() - started
        finished = [r for r in records if r.result]
        describe(
            f"{workers} worker(s), detector {args.detector_mode}",
            [r.result["wall_time_s"] for r in finished],
            [r.result["exec_time_s"] for r in finished],
            elapsed,
        )
        print(
            f"<!-- success rate {statistics.fmean(r.success for r in records):.2f}, errors "
            f"{sum(r.error is not None for r in records)} -->"
        )


if __name__ == "__main__":
    main()
