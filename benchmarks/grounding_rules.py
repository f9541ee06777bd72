"""Grounding accuracy of the paraphrase rules (the default `ground` of every planner backend) on the
held-out phrasings of `doremi planner dataset`: how many ground to the right canonical instruction,
per task family, and over the goals the task contract allows (a stack of 2 to 4 blocks).

    doremi planner dataset            # writes .cache/planner/dataset (about 20 s)
    python benchmarks/grounding_rules.py --split test
"""

import argparse
import collections
import json
from pathlib import Path

from language.goals import OBJECT_COUNTS, parse_goal
from services.planner.learned.evaluate import read_by_rules


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=Path(".cache/planner/dataset"))
    parser.add_argument("--split", default="test", choices=["train", "val", "test"])
    args = parser.parse_args()
    hits, total, outside, misses = collections.Counter(), collections.Counter(), 0, []
    for line in (args.data / f"ground-{args.split}.jsonl").read_text().splitlines():
        row = json.loads(line)
        goal = parse_goal(row["canonical"])
        low, high = OBJECT_COUNTS.get(goal.family, (0, 99))
        if not low <= len(goal.objects) <= high:  # a goal no task can be given (e.g. a stack of 5)
            outside += 1
            continue
        grounded = read_by_rules(row)
        total[row["family"]] += 1
        if grounded == row["canonical"]:
            hits[row["family"]] += 1
        else:
            misses.append({"instruction": row["instruction"], "expected": row["canonical"], "got": grounded})
    report = {
        "split": args.split,
        "accuracy": round(sum(hits.values()) / max(1, sum(total.values())), 4),
        "grounded": sum(hits.values()),
        "phrasings": sum(total.values()),
        "outside_the_task_contract": outside,
        "by_family": {f: f"{hits[f]}/{total[f]}" for f in sorted(total)},
        "misses": misses[:10],
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
