"""DoReMi's step checks measured on paired episodes (docs/results.md "Paired episodes"): Inner
Monologue and DoReMi at Table 1's drop levels (pick-place p = 0.2, 0.3; stacking with drop 0.1 at
n = 0..3), the same seeds and disturbance draws, ground-truth detector, symbolic planner, fast
clock. DoReMi's checks are set per run, so one run per variant gives the ablation:

    PYTHONPATH=. .venv/bin/python benchmarks/paired_checks.py --out runs/paired-k1 \\
        [--seeds 4 --episodes 12 --workers 2] [--checks end,effect|end|effect|none] [--step-end-k 1] [--room]
        [--levels n=0,p=0.2] [--base-seed 0]

``--levels`` keeps only the drop levels with those labels (more pairs where the saving's variance
needs them, docs/theory.md); ``--base-seed`` offsets every episode's seed.

``--room`` runs Table 2's hardest levels instead (obstacles d = 0.6, move-box p = 0.04,
prepare-food p = 0.04) with SayCan, IM, DoReMi and IM-Oracle: the room's paired saving and the
success ordering where the machine cannot afford the whole of Table 2.

Each run writes the eval's results.json and table.md (its "DoReMi against IM on paired episodes"
section) and prints the saving per level with its 95 % paired-t interval.
"""

import argparse
import os
from pathlib import Path

from evaluation.engine import InProcessStack
from evaluation.suites import (
    DOREMI,
    IM,
    IM_ORACLE,
    MOVE_BOX,
    OBSTACLE,
    PICK_PLACE_DROP,
    PREPARE_FOOD,
    SAYCAN,
    STACK_NOISE_DROP,
    SUITES,
    Setting,
    Suite,
)
from evaluation.sweep import SweepOptions, run_suite

CHECKS_ENV, STEP_END_K_ENV = "DOREMI_CHECKS", "DOREMI_STEP_END_K"


def stack(**kwargs) -> InProcessStack:
    """The eval's runner factory, with DoReMi built as this run's environment says (worker processes)."""
    from orchestrator.policies import registry
    from orchestrator.policies.doremi import DoReMi
    from orchestrator.policies.step_checks import STEP_END_K

    checks = {c.strip() for c in os.environ.get(CHECKS_ENV, "end,effect").split(",")}
    k = int(os.environ.get(STEP_END_K_ENV, STEP_END_K))
    registry.POLICIES["doremi"] = lambda spec: DoReMi(
        end_check="end" in checks, effect_check="effect" in checks, step_end_k=k
    )
    return InProcessStack(**kwargs)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--seeds", type=int, default=4)
    parser.add_argument("--episodes", type=int, default=12)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--checks", default="end,effect", help="DoReMi's step checks: end,effect | end | effect | none")
    parser.add_argument("--step-end-k", type=int, default=1, help='"no" answers in a row at a step\'s end')
    parser.add_argument("--levels", help="only the drop levels with these labels, comma-separated (e.g. n=0)")
    parser.add_argument("--base-seed", type=int, default=0, help="offsets every episode's seed")
    parser.add_argument(
        "--room", action="store_true", help="Table 2's hardest levels with SayCan, IM, DoReMi, IM-Oracle instead"
    )
    args = parser.parse_args()
    os.environ[CHECKS_ENV], os.environ[STEP_END_K_ENV] = args.checks, str(args.step_end_k)
    if args.room:
        settings = tuple(Setting(s.name, s.task, s.levels[-1:]) for s in (OBSTACLE, MOVE_BOX, PREPARE_FOOD))
        SUITES["paired"] = Suite(
            "paired",
            "Table 2's hardest levels",
            settings,
            (SAYCAN, IM, DOREMI, IM_ORACLE),
            ("success", "exec_time"),
            5,
            20,
        )
    else:
        settings = (Setting(PICK_PLACE_DROP.name, PICK_PLACE_DROP.task, PICK_PLACE_DROP.levels[1:]), STACK_NOISE_DROP)
        if args.levels:
            wanted = {label.strip() for label in args.levels.split(",")}
            settings = tuple(
                Setting(s.name, s.task, tuple(lv for lv in s.levels if lv.label in wanted)) for s in settings
            )
            settings = tuple(s for s in settings if s.levels)
            if not settings:
                parser.error(f"--levels {args.levels!r}: no drop level has those labels (p=0.2, p=0.3, n=0 ... n=3)")
        SUITES["paired"] = Suite(
            "paired",
            "DoReMi against IM at Table 1's drop levels",
            settings,
            (IM, DOREMI),
            ("success", "exec_time"),
            4,
            12,
        )
    options = SweepOptions(
        seeds=args.seeds,
        episodes=args.episodes,
        base_seed=args.base_seed,
        workers=args.workers,
        runner=f"{__name__ if __name__ != '__main__' else 'benchmarks.paired_checks'}:stack",
        planner_backend="symbolic",
        detector_backend="none",
        detector_mode="oracle",
        command=f"benchmarks/paired_checks.py --checks {args.checks} --step-end-k {args.step_end_k}"
        + (" --room" if args.room else "")
        + (f" --levels {args.levels}" if args.levels else "")
        + (f" --base-seed {args.base_seed}" if args.base_seed else ""),
        quiet=True,
    )
    document = run_suite("paired", args.out, options)
    print(f"checks={args.checks} step_end_k={args.step_end_k}, {args.seeds}x{args.episodes} pairs per level")
    for row in document["paired"]:
        ci = row["ci95_s"]
        interval = "-" if ci is None else f"[{ci[0]:+.2f}, {ci[1]:+.2f}]"
        print(f"{row['setting']} {row['level']}: {row['both_solved']}/{row['pairs']} pairs, saving ", end="")
        print(f"{row['mean_saving_s']:+.3f} s {interval}; {row['breakdown']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
