"""Grounding of stack phrasings that no split of `doremi planner dataset` has: how far the fine-tuned
planner's grounding reaches past its templates, beside the paraphrase rules that check it.

Each phrasing below says a three-block stack's order in a shape no template of `learned/phrasings.py`
uses (the last two are near the held-out test template "order the blocks into a stack, bottom X,
top Z, Y between"); each is filled with the blocks of the first test-split three-block stacks and
grounded among that row's candidates. The served figure is what `POST /v1/ground` answers right:
the model's goal, where the rules read the same one.

    doremi planner dataset            # writes .cache/planner/dataset (about 20 s)
    python benchmarks/grounding_probe.py --stacks 20 [--adapter DIR] [--ground-adapter DIR]
"""

import argparse
import json
import re
from pathlib import Path

from services.planner.learned import dataset
from services.planner.learned.evaluate import read_by_rules

PHRASINGS = [
    "Put {X} down first, then {Y}, and {Z} goes on top",
    "{Z} on the top, {X} on the bottom, {Y} in the middle",
    "Make a tower where {Y} sits between {X} below and {Z} above",
    "Lowest block {X}; highest {Z}; {Y} in the centre",
    "stack: top {Z}, middle {Y}, bottom {X}",
    "I'd like {X} as the foundation, {Z} at the top, {Y} in between",
    "Build from the bottom up: {X}, {Y}, {Z}",
    "Stack {Y} on {X} and {Z} on {Y}",
    "{X} first, {Y} second, {Z} last, in a stack",
    "the tower should read {Z}, {Y}, {X} from the top down",
    "Order the blocks into a stack, bottom {X}, top {Z}, {Y} between",
    "Stack the blocks, base {X}, uppermost {Z}, middle {Y}",
]
_THREE = re.compile(r"^Stack blocks in the order of (\w+), (\w+), and (\w+)$")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--data", type=Path, default=dataset.DEFAULT_DIR)
    parser.add_argument("--stacks", type=int, default=20, help="test-split three-block stacks to fill in")
    parser.add_argument("--adapter", default="auto", help="planning adapter (hf_adapter)")
    parser.add_argument("--ground-adapter", default="auto", help="grounding adapter (hf_ground_adapter)")
    args = parser.parse_args()

    import torch

    from services.planner.backends.hf import HFPlanner
    from services.planner.config import PlannerSettings

    torch.set_num_threads(1)
    planner = HFPlanner(PlannerSettings(backend="hf", hf_adapter=args.adapter, hf_ground_adapter=args.ground_adapter))
    rows = [r for r in dataset.load(args.data, "ground", "test") if _THREE.match(r["canonical"])][: args.stacks]
    per_phrasing = []
    for phrasing in PHRASINGS:
        model = rules = served = 0
        for row in rows:
            x, y, z = _THREE.match(row["canonical"]).groups()
            probe = dict(row, instruction=phrasing.format(X=x, Y=y, Z=z))
            goal, _ = planner.ground_instruction(probe["instruction"], probe["candidates"])
            by_rules = read_by_rules(probe)
            model += goal == row["canonical"]
            rules += by_rules == row["canonical"]
            served += goal == row["canonical"] == by_rules
        per_phrasing.append({"phrasing": phrasing, "model": model, "rules": rules, "served": served})
    total = len(rows) * len(PHRASINGS)
    report = {
        "grounding_model": planner.ground_model_id,
        "stacks": len(rows),
        "model": round(sum(p["model"] for p in per_phrasing) / total, 4),
        "rules": round(sum(p["rules"] for p in per_phrasing) / total, 4),
        "served": round(sum(p["served"] for p in per_phrasing) / total, 4),
        "per_phrasing": per_phrasing,
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
