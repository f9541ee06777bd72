"""Some episodes of a `doremi eval` run again on the in-process stack as configured now, beside their record.

For a change that should move a few episodes (new detector weights for one failure mode) without
rerunning the whole sweep: the episodes of ``RESULTS`` whose column, setting and goal objects match
run again with the same task (seed, disturbances, policy, clock), on the services the environment
configures (e.g. ``DETECTOR_SCENE_MODELS='{"room": "runs/room-v5"}'``), and success, violations and
the detector's in-loop confusion are printed before → after. With ``--out DIR`` the run is written
again as a run folder (results.json, table.md, plots): the source's episodes with the rerun ones
replaced and its cells and paired rows recomputed, so every tool that reads a run reads it.

    DETECTOR_SCENE_MODELS='{"room": "runs/room-v5"}' .venv/bin/python benchmarks/rerun_episodes.py \\
        runs/table2-learned-v4-5x20 --variant DoReMi --setting Move-box --object "green box" --planner-backend symbolic
    … benchmarks/rerun_episodes.py runs/table2-learned-v5-5x20 --variant DoReMi,IM --setting Prepare-food \
        --planner-backend symbolic --out runs/table2-learned-v6-5x20
"""

import argparse
import dataclasses
import json
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from evaluation.engine import InProcessStack  # noqa: E402
from evaluation.report import load_results, records_of, write_outputs  # noqa: E402
from evaluation.suites import SUITES  # noqa: E402
from schemas.orchestrator import TaskCreate  # noqa: E402


def selected(document: dict, variants: list[str], setting: str, obj: str | None, limit: int) -> list[dict]:
    chosen = [
        e
        for e in document["episodes"]
        if e["variant"] in variants
        and e["setting"].startswith(setting)
        and e["result"]
        and (obj is None or obj in (e["result"]["goal"] or {}).get("objects", []))
    ]
    return chosen[:limit] if limit else chosen


def run_dir(path: str | Path) -> Path:
    """A run named by its folder or its results.json: the folder, resolved."""
    p = Path(path)
    return (p if p.is_dir() or p.suffix != ".json" else p.parent).resolve()


def summary(results: list[dict]) -> dict:
    confusion = {k: sum(r["detector_confusion"][k] for r in results) for k in ("tp", "tn", "fp", "fn")}
    held = confusion["tp"] + confusion["fn"]
    return {
        "episodes": len(results),
        "success": sum(r["success"] for r in results),
        "violations": sum(len(r["violations"]) for r in results),
        "false_violated_share": round(confusion["fn"] / held, 4) if held else None,
        "mean_exec_time_s": round(sum(r["exec_time_s"] for r in results) / max(1, len(results)), 2),
        **confusion,
    }


def write_rerun(source: dict, episodes: list[dict], after: list[dict], args: argparse.Namespace, wall_s: float) -> None:
    """``source`` again as a run folder in ``args.out``, each rerun episode's result replaced by its new one."""
    new_result = {id(e): result for e, result in zip(episodes, after, strict=True)}
    records = [
        dataclasses.replace(record, result=new_result[id(row)]) if id(row) in new_result else record
        for record, row in zip(records_of(source), source["episodes"], strict=True)
    ]
    meta = {k: v for k, v in source.items() if k not in ("suite", "title", "cells", "acceptance", "paired", "episodes")}
    meta["rerun"] = {
        "source": str(args.results),
        "command": " ".join(sys.argv),
        "variants": args.variant,
        "setting": args.setting,
        "object": args.object,
        "episodes": len(episodes),
        "detector_scene_models": os.environ.get("DETECTOR_SCENE_MODELS"),
        "wall_s": wall_s,
    }
    write_outputs(SUITES[source["suite"]], records, meta, Path(args.out))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", help="results.json of a doremi eval run, or its folder")
    ap.add_argument("--variant", required=True, help="the column as the table names it, or several: DoReMi,IM")
    ap.add_argument("--setting", default="", help="the setting's name starts with this (e.g. Move-box)")
    ap.add_argument("--object", help="only episodes whose goal names this object (e.g. 'green box')")
    ap.add_argument("--limit", type=int, default=0, help="at most this many episodes (0: all)")
    ap.add_argument("--planner-backend", help="planner backend of the in-process stack (default: PLANNER_BACKEND)")
    ap.add_argument("--out", type=Path, help="write the run again here, the rerun episodes replaced (a run folder)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    source = load_results(args.results)
    variants = [v.strip() for v in args.variant.split(",") if v.strip()]
    if args.out and args.out.resolve() == run_dir(args.results):
        print("--out must not be the source run", file=sys.stderr)
        return 2
    episodes = selected(source, variants, args.setting, args.object, args.limit)
    if not episodes:
        print("no episode of the run matches", file=sys.stderr)
        return 1
    stack = InProcessStack(planner_backend=args.planner_backend)
    started = time.monotonic()
    try:
        after = [stack.run(TaskCreate.model_validate(e["task"])).model_dump(mode="json") for e in episodes]
    finally:
        stack.close()
    out = {
        "before": summary([e["result"] for e in episodes]),
        "after": summary(after),
        "per_level": {},
        "wall_s": round(time.monotonic() - started, 1),
    }
    for e, result in zip(episodes, after, strict=True):
        level = out["per_level"].setdefault(f"{e['setting']} {e['level']}", {"episodes": 0, "before": 0, "after": 0})
        level["episodes"] += 1
        level["before"] += e["result"]["success"]
        level["after"] += result["success"]
    if args.out:
        write_rerun(source, episodes, after, args, out["wall_s"])
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for name in ("episodes", "success", "violations", "false_violated_share", "mean_exec_time_s", "fn", "tp"):
        print(f"{name}: {out['before'][name]} -> {out['after'][name]}")
    for level, counts in out["per_level"].items():
        print(f"  {level}: {counts['before']} -> {counts['after']} of {counts['episodes']}")
    print(f"({out['wall_s']} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
