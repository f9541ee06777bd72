"""A learned-detector sweep of some columns beside the ground-truth sweep of the same suite and seeds.

A paper-size room sweep costs about 3 h on one core; SayCan asks no detector and IM-Oracle's
answers come from the sim, so a learned-detector rerun needs only the columns that ask the
detector (``doremi eval --columns DoReMi,IM``). This script puts the two runs together: every
column's success per level (the learned run's where it ran, the ground-truth run's for the
detector-free columns), DoReMi with the ground truth beside it, and issue #16/#22's checks: DoReMi
≥ IM at every disturbed level, DoReMi within 5 points of DoReMi with the ground truth, and the
paper's ordering SayCan < IM < DoReMi ≤ IM-Oracle at each setting's hardest level.

``--check`` names a run that has every column in both detector modes' sense (a full learned run at
a small size): the detector-free columns' episodes there must equal the ground-truth run's, which
is what licenses taking them from it.

    .venv/bin/doremi eval --suite table2 --seeds 5 --episodes 20 --out runs/table2-learned-v4-5x20 \
        --workers 1 --planner-backend symbolic --columns DoReMi,IM
    .venv/bin/python benchmarks/learned_vs_truth.py runs/table2-learned-v4-5x20 runs/table2-gt-5x20 \
        --check runs/table2-learned-v4-5x2
"""

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.compare_runs import episodes_by_key  # noqa: E402
from evaluation.report import load_results  # noqa: E402

DETECTOR_FREE = ("saycan", "im_oracle")  # policies that never ask the detector service
ORDER = ("SayCan", "IM", "DoReMi", "IM-Oracle")


def paper_ordering(task: str, saycan: float, im: float, doremi: float, oracle: float) -> bool:
    """The ordering the paper's table shows at a setting's hardest level: SayCan < IM < DoReMi ≤
    IM-Oracle (Table 1; Table 2's move box and prepare food). At obstacles the paper has SayCan = IM
    = IM-Oracle < DoReMi (40, 40, 40, 90 at d = 0.6): a success answer after a walk comes too late
    for an obstacle met on the way, so there it reads SayCan ≤ IM < DoReMi."""
    if task == "obstacle_avoidance":
        return saycan <= im < doremi
    return saycan < im < doremi <= oracle


def check_detector_free(full: dict, truth: dict) -> tuple[int, int]:
    """(episodes of the detector-free columns in ``full`` that end as in ``truth``, episodes compared)."""
    by_key = episodes_by_key(truth)
    same = compared = 0
    for key, e in episodes_by_key(full).items():
        other = by_key.get(key)
        if e["policy"] not in DETECTOR_FREE or other is None:
            continue
        compared += 1
        same += all(e["result"][f] == other["result"][f] for f in ("success", "exec_time_s", "n_plans"))
    return same, compared


def success_table(learned: dict, truth: dict) -> dict[tuple[str, str], dict[str, float]]:
    """(setting, level) → column → success %, the learned run's columns first, then the ground truth's
    detector-free ones, and 'DoReMi, ground truth'."""
    table: dict[tuple[str, str], dict[str, float]] = {}
    for cell in learned["cells"]:
        table.setdefault((cell["setting"], cell["level"]), {})[cell["variant"]] = cell["success_pct"]["mean"]
    for cell in truth["cells"]:
        row = table.get((cell["setting"], cell["level"]))
        if row is None:
            continue
        if cell["policy"] in DETECTOR_FREE and cell["variant"] not in row:
            row[cell["variant"]] = cell["success_pct"]["mean"]
        if cell["variant"] == "DoReMi":
            row["DoReMi, ground truth"] = cell["success_pct"]["mean"]
    return table


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("learned", type=Path, help="the learned-detector run (some columns)")
    ap.add_argument("truth", type=Path, help="the ground-truth run of the same suite and seeds")
    ap.add_argument("--check", type=Path, help="a full learned run: its detector-free episodes must match truth's")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    learned, truth = load_results(args.learned), load_results(args.truth)
    if learned["suite"] != truth["suite"] or learned["base_seed"] != truth["base_seed"]:
        print("the two runs are not the same suite and seeds", file=sys.stderr)
        return 2
    out: dict = {}
    if args.check:
        same, compared = check_detector_free(load_results(args.check), truth)
        out["detector_free_identical"] = [same, compared]
        if same != compared:
            print(f"detector-free columns differ: {same} of {compared} episodes the same", file=sys.stderr)
            return 1
    table = success_table(learned, truth)
    paired = {(p["setting"], p["level"]): p for p in learned.get("paired", [])}
    settings: dict[str, list[str]] = {}
    for setting, level in table:
        settings.setdefault(setting, []).append(level)
    tasks, disturbed_levels = {}, set()
    for e in learned["episodes"]:
        tasks[e["setting"]] = e["task"]["task"]
        if any(e["task"]["disturbances"].values()):
            disturbed_levels.add((e["setting"], e["level"]))
    rows, checks = [], {"doremi_ge_im": [], "within_5_of_truth": [], "ordering_at_hardest": []}
    for (setting, level), row in table.items():
        disturbed = (setting, level) in disturbed_levels
        pair = paired.get((setting, level))
        rows.append(
            {
                "setting": setting,
                "level": level,
                **row,
                "paired": pair and {k: pair[k] for k in ("pairs", "both_solved", "mean_saving_s", "ci95_s")},
            }
        )
        if disturbed and "DoReMi" in row and "IM" in row:
            checks["doremi_ge_im"].append([setting, level, row["DoReMi"] >= row["IM"]])
        if disturbed and "DoReMi, ground truth" in row:
            checks["within_5_of_truth"].append([setting, level, row["DoReMi"] >= row["DoReMi, ground truth"] - 5])
        if level == settings[setting][-1] and all(c in row for c in ORDER):
            checks["ordering_at_hardest"].append(
                [setting, level, paper_ordering(tasks[setting], *(row[c] for c in ORDER))]
            )
    out.update(rows=rows, checks=checks)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    columns = [
        c
        for c in ("SayCan", "IM", "Periodic replan", "DoReMi", "IM-Oracle", "DoReMi, ground truth")
        if any(c in r for r in table.values())
    ]
    print("| Task | Level | " + " | ".join(columns) + " | paired saving s (95 % CI) |")
    print("| --- " * (len(columns) + 3) + "|")
    for r in rows:
        p = r["paired"]
        saving = "-" if not p else f"{p['mean_saving_s']:+.2f} [{p['ci95_s'][0]:+.2f}, {p['ci95_s'][1]:+.2f}]"
        cells = " | ".join("-" if c not in r else f"{r[c]:.0f}" for c in columns)
        print(f"| {r['setting']} | {r['level']} | {cells} | {saving} |")
    if "detector_free_identical" in out:
        same, compared = out["detector_free_identical"]
        print(
            f"\ndetector-free columns (SayCan, IM-Oracle) in {args.check}: {same} of {compared} episodes "
            "as in the truth"
        )
    for name, results in checks.items():
        failed = [f"{s} {lv}" for s, lv, ok in results if not ok]
        print(
            f"{name}: {sum(ok for *_, ok in results)} of {len(results)}"
            + (f" (not: {'; '.join(failed)})" if failed else "")
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
