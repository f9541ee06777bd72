"""Two `doremi eval` runs of the same suite and seeds, cell by cell: success and time side by side.

Used to hold one planner to another (issue: the `hf` default within 2 points of `symbolic`'s
success per cell), or any two runs that differ in one setting. Cells are matched by setting, level,
variant and policy; episodes by their seed, so the per-episode agreement counts the same draws.

    .venv/bin/doremi eval --suite table1 --seeds 4 --episodes 6 --out runs/t1-symbolic \
        --planner-backend symbolic --detector-mode oracle --detector-backend none
    .venv/bin/doremi eval --suite table1 --seeds 4 --episodes 6 --out runs/t1-hf \
        --planner-backend hf --detector-mode oracle --detector-backend none
    .venv/bin/python benchmarks/compare_runs.py runs/t1-symbolic runs/t1-hf --tolerance 2
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evaluation.report import load_results  # noqa: E402


def _key(cell: dict) -> tuple[str, str, str, str]:
    return cell["setting"], cell["level"], cell["variant"], cell["policy"]


def episodes_by_key(document: dict) -> dict[tuple, dict]:
    """A run's episodes by (setting, level, variant, policy, seed): the same draw in another run."""
    return {(*_key(e), e["seed"]): e for e in document["episodes"]}


def _success(episode: dict) -> bool:
    return bool(episode["result"] and episode["result"]["success"])


def compare(a: dict, b: dict, tolerance: float) -> tuple[list[str], dict]:
    cells_a = {_key(c): c for c in a["cells"]}
    cells_b = {_key(c): c for c in b["cells"]}
    shared = [k for k in cells_a if k in cells_b]
    lines = [
        "| Setting | Level | Policy | SR % A | SR % B | B − A | Time s A | Time s B |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: |",
    ]
    worst, within = 0.0, 0
    for key in shared:
        ca, cb = cells_a[key], cells_b[key]
        sa, sb = ca["success_pct"]["mean"], cb["success_pct"]["mean"]
        diff = (sb or 0.0) - (sa or 0.0)
        worst = max(worst, abs(diff))
        within += abs(diff) <= tolerance
        ta, tb = ca["exec_time_s"]["mean"], cb["exec_time_s"]["mean"]
        lines.append(
            f"| {key[0]} | {key[1]} | {key[3]} | {sa:.1f} | {sb:.1f} | {diff:+.1f} | "
            f"{'—' if ta is None else f'{ta:.2f}'} | {'—' if tb is None else f'{tb:.2f}'} |"
        )
    ea, eb = episodes_by_key(a), episodes_by_key(b)
    paired = [k for k in ea if k in eb]
    agree = sum(_success(ea[k]) == _success(eb[k]) for k in paired)
    summary = {
        "cells": len(shared),
        "cells_within_tolerance": within,
        "max_abs_difference_points": round(worst, 2),
        "episodes_paired": len(paired),
        "episodes_same_outcome": agree,
        "successes_a": sum(_success(ea[k]) for k in paired),
        "successes_b": sum(_success(eb[k]) for k in paired),
    }
    return lines, summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("a", type=Path, help="results.json (or its folder) of the reference run")
    parser.add_argument("b", type=Path, help="results.json (or its folder) of the run held to it")
    parser.add_argument("--tolerance", type=float, default=2.0, help="points of success a cell may differ by")
    args = parser.parse_args()
    lines, summary = compare(load_results(args.a), load_results(args.b), args.tolerance)
    print("\n".join(lines))
    print()
    print(
        f"{summary['cells_within_tolerance']} of {summary['cells']} cells within {args.tolerance:g} points "
        f"(largest difference {summary['max_abs_difference_points']:g}); "
        f"{summary['episodes_same_outcome']} of {summary['episodes_paired']} paired episodes end the same "
        f"(successes A {summary['successes_a']}, B {summary['successes_b']})"
    )


if __name__ == "__main__":
    main()
