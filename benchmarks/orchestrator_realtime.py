"""Realtime-clock timing of the orchestrator: monitor tick jitter while a skill runs, and abort
latency (violation raised → skill aborted on the sim), over real in-process planner and sim
services with the ground-truth detector and random drops (so there are violations to abort).

    .venv/bin/python benchmarks/orchestrator_realtime.py [--episodes 6] [--drop-p 0.5] [--detector-mode oracle]
"""

import argparse
import asyncio
import os
import platform
import statistics
import time

os.environ.setdefault("MUJOCO_GL", "osmesa")


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    if not ordered:
        return float("nan")
    k = (len(ordered) - 1) * q
    lo, hi = int(k), min(int(k) + 1, len(ordered) - 1)
    return ordered[lo] + (ordered[hi] - ordered[lo]) * (k - lo)


async def main(args: argparse.Namespace) -> None:
    from orchestrator.clock import make_clock
    from orchestrator.config import OrchestratorSettings
    from orchestrator.engine import Episode
    from orchestrator.policies import make_policy
    from orchestrator.stack import needed_services, open_stack
    from schemas.orchestrator import TaskCreate

    settings = OrchestratorSettings(db_path=":memory:")
    lateness, intervals, aborts, wall, sim = [], [], [], 0.0, 0.0
    violations = successes = missed = 0
    async with open_stack(settings, include=needed_services(args.detector_mode)) as services:
        for seed in range(args.episodes):
            task = TaskCreate(
                task="stack_in_order",
                instruction="Stack blocks in the order of blue, red, and green",
                seed=seed,
                clock="realtime",
                detector=args.detector_mode,
                disturbances={"drop_p": args.drop_p},
            )
            episode = Episode(task, services, make_clock("realtime"), settings, policy=make_policy(task))
            start = time.perf_counter()
            result = await episode.run()
            wall += time.perf_counter() - start
            sim += result.exec_time_s
            lateness += episode.recorder.tick_lateness_s
            r = episode.recorder
            # period jitter: consecutive ticks of the same step (a new step restarts the schedule)
            pairs = zip(zip(r.tick_steps, r.tick_lateness_s), zip(r.tick_steps[1:], r.tick_lateness_s[1:]))
            intervals += [abs(b - a) for (sa, a), (sb, b) in pairs if sa == sb]
            aborts += result.abort_latencies_s
            violations += len(result.violations)
            successes += result.success
            missed += result.missed_ticks
            print(
                f"seed {seed}: success={result.success} sim={result.exec_time_s:.2f}s "
                f"violations={len(result.violations)} "
                f"ticks={len(episode.recorder.tick_lateness_s)} missed={result.missed_ticks}",
                flush=True,
            )

    ms = lambda xs, q: percentile(xs, q) * 1000  # noqa: E731
    print()
    print(
        f"machine: {platform.machine()} {os.cpu_count()} CPU(s), load average {os.getloadavg()[0]:.1f}; "
        f"python {platform.python_version()}"
    )
    print(
        f"episodes: {args.episodes} (successes {successes}), sim {sim:.1f} s in wall {wall:.1f} s "
        f"(realtime factor {sim / wall:.2f})"
    )
    print(f"monitor ticks: {len(lateness)}, missed {missed}")
    print(
        f"tick lateness vs absolute deadline (ms): p50 {ms(lateness, 0.5):.2f}  p95 {ms(lateness, 0.95):.2f}  "
        f"p99 {ms(lateness, 0.99):.2f}  max {max(lateness) * 1000:.2f}"
    )
    print(
        f"tick period jitter |Δ lateness| (ms): p50 {ms(intervals, 0.5):.2f}  p95 {ms(intervals, 0.95):.2f}  "
        f"p99 {ms(intervals, 0.99):.2f}"
    )
    if aborts:
        print(
            f"abort latency (ms, n={len(aborts)}): p50 {ms(aborts, 0.5):.2f}  p95 {ms(aborts, 0.95):.2f}  "
            f"max {max(aborts) * 1000:.2f}  mean {statistics.mean(aborts) * 1000:.2f}"
        )
    print(f"violations: {violations}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--drop-p", type=float, default=0.5)
    parser.add_argument("--detector-mode", choices=["oracle", "service"], default="oracle")
    asyncio.run(main(parser.parse_args()))
