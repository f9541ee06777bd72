"""One run folder from a `doremi eval` run and several `rerun_episodes.py --out` folders made from it.

Reruns of different columns or settings can run side by side, one per core (each
``rerun_episodes.py SOURCE --variant … --setting … --out DIR``); this writes SOURCE again with every
rerun folder's episodes in place of its own — the episodes each rerun selected (its recorded
columns, setting and object), nothing else — and the cells and paired rows recomputed, as one
``rerun_episodes.py`` run over all of them would have written it.

    .venv/bin/python benchmarks/merge_reruns.py runs/table2-learned-v5-5x20 \\
        runs/t2-v8-pf-doremi runs/t2-v8-pf-im --out runs/table2-learned-v8-5x20
"""

import argparse
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks.compare_runs import episodes_by_key  # noqa: E402
from benchmarks.rerun_episodes import run_dir, selected  # noqa: E402
from evaluation.report import load_results, records_of, write_outputs  # noqa: E402
from evaluation.suites import SUITES  # noqa: E402


def rerun_rows(rerun: dict) -> list[dict]:
    """The episodes a rerun folder reran: what its recorded selection picks (``rerun_episodes.selected``)."""
    selection = rerun["rerun"]
    variants = [v.strip() for v in selection["variants"].split(",") if v.strip()]  # as --variant gave them
    return selected(rerun, variants, selection.get("setting") or "", selection.get("object"), 0)


def merge(source: dict, source_path: str, reruns: list[tuple[str, dict]]) -> tuple[list, dict]:
    """SOURCE's records with each rerun's episodes replaced, and the run's meta with every rerun recorded."""
    replaced: dict[tuple, dict] = {}
    keys = list(episodes_by_key(source))  # in the source's episode order
    for path, rerun in reruns:
        if "rerun" not in rerun:
            raise ValueError(f"{path} is not a rerun_episodes.py --out folder (no 'rerun' in its results)")
        if run_dir(rerun["rerun"]["source"]) != run_dir(source_path):
            raise ValueError(f"{path} was rerun from {rerun['rerun']['source']}, not from {source_path}")
        for key, row in episodes_by_key({"episodes": rerun_rows(rerun)}).items():
            if key in replaced:
                raise ValueError(f"{path} reran an episode another rerun folder also reran: {key}")
            replaced[key] = row["result"]
    records = [
        dataclasses.replace(record, result=replaced[key]) if key in replaced else record
        for record, key in zip(records_of(source), keys, strict=True)
    ]
    meta = {k: v for k, v in source.items() if k not in ("suite", "title", "cells", "acceptance", "paired", "episodes")}
    meta["rerun"] = {
        "source": source_path,
        "merged": [{"folder": path, **rerun["rerun"]} for path, rerun in reruns],
        "episodes": len(replaced),
        "wall_s": round(sum(rerun["rerun"]["wall_s"] for _, rerun in reruns), 1),
    }
    return records, meta


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("source", help="the doremi eval run the reruns were made from (folder or results.json)")
    ap.add_argument("reruns", nargs="+", help="rerun_episodes.py --out folders of that run")
    ap.add_argument("--out", type=Path, required=True, help="the merged run folder")
    args = ap.parse_args()
    source = load_results(args.source)
    if args.out.resolve() == run_dir(args.source):
        print("--out must not be the source run", file=sys.stderr)
        return 2
    try:
        records, meta = merge(source, args.source, [(path, load_results(path)) for path in args.reruns])
    except ValueError as exc:
        print(f"merge_reruns: {exc}", file=sys.stderr)
        return 2
    write_outputs(SUITES[source["suite"]], records, meta, args.out)
    print(f"{meta['rerun']['episodes']} episodes from {len(args.reruns)} rerun folders -> {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
