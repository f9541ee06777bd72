"""The paired DoReMi-vs-IM measurement of docs/notes-paired.md: Table 1's disturbed drop levels
(pick-place p = 0.2, 0.3; stacking with drop 0.1 at n = 0, 3), IM and DoReMi only.

Use: ``python scripts/paired_measure.py OUT SEEDS EPISODES [RUNNER]`` (oracle detector, fast
clock, symbolic planner, 2 workers); RUNNER e.g. ``scripts.doremi_ablation:stack``."""

import sys
from pathlib import Path

from evaluation.suites import DOREMI, IM, PICK_PLACE_DROP, STACK_NOISE_DROP, SUITES, Setting, Suite
from evaluation.sweep import SweepOptions, run_suite


def main() -> int:
    out, seeds, episodes = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    runner = sys.argv[4] if len(sys.argv) > 4 else None
    pick = Setting(PICK_PLACE_DROP.name, PICK_PLACE_DROP.task, PICK_PLACE_DROP.levels[1:])
    stack = Setting(STACK_NOISE_DROP.name, STACK_NOISE_DROP.task, STACK_NOISE_DROP.levels[::3])
    SUITES["paired"] = Suite("paired", "Paired DoReMi vs IM at drop levels", (pick, stack), (IM, DOREMI), ("success", "exec_time"), 4, 12)
    options = SweepOptions(
        seeds=seeds, episodes=episodes, workers=2, runner=runner, planner_backend="symbolic",
        detector_mode="oracle", command=" ".join(sys.argv), quiet=True,
    )
    document = run_suite("paired", out, options)
    for row in document["paired"]:
        print(row["setting"][:30], row["level"], "pairs", row["pairs"], "both", row["both_solved"],
              "saving", row["mean_saving_s"], "ci", row["ci95_s"])
        for variant, parts in row["breakdown"].items():
            print("   ", variant, parts)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
