"""``doremi planner dataset | train | eval | export``: the learned planner's data, training and evaluation."""

import argparse
import json
import os
from pathlib import Path

from services.planner.config import PACKAGED_SMOLLM2
from services.planner.learned.dataset import DEFAULT_DIR


def register(subparsers: argparse._SubParsersAction) -> None:
    planner = subparsers.add_parser("planner", help="the learned planner: dataset, LoRA training, evaluation")
    commands = planner.add_subparsers(dest="planner_command", metavar="COMMAND", required=True)

    data = commands.add_parser("dataset", help="planning and grounding examples from the symbolic expert")
    data.add_argument("--out", type=Path, default=DEFAULT_DIR, help="folder of the jsonl files and manifest")
    data.set_defaults(func=dataset_command)

    train = commands.add_parser("train", help="LoRA of SmolLM2 on the dataset, on a CPU")
    train.add_argument("--data", type=Path, default=DEFAULT_DIR)
    train.add_argument(
        "--out",
        type=Path,
        help="where the adapter and training.json go (default: the committed adapter's folder, "
        "services/planner/learned/adapter, or ground-adapter with --only ground)",
    )
    train.add_argument(
        "--only",
        choices=["plan", "ground"],
        help="train on one kind of example: planning states, or grounding examples (a grounding adapter)",
    )
    train.add_argument("--model", default=PACKAGED_SMOLLM2, help="base model (hf_model setting)")
    train.add_argument(
        "--max-plan", type=int, default=0, help="planning states used at most, in whole episodes (0: all)"
    )
    train.add_argument("--max-ground", type=int, default=1000, help="grounding examples used at most")
    train.add_argument("--epochs", type=int, default=1)
    train.add_argument("--batch", type=int, default=4, help="rows a step: packed episodes or grounding examples")
    train.add_argument(
        "--max-row-tokens",
        type=int,
        default=1024,
        help="split a packed episode longer than this into rows at state boundaries (0: never)",
    )
    train.add_argument("--lr", type=float, default=1e-3)
    train.add_argument("--rank", type=int, default=16)
    train.add_argument("--layers", type=int, default=12, help="decoder layers kept: the first N-1 and the last")
    train.add_argument("--top-layers", type=int, default=12, help="LoRA on this many top decoder layers")
    train.add_argument("--threads", type=int, default=1)
    train.add_argument("--steps", type=int, default=0, help="stop after this many steps (0: the epochs)")
    train.add_argument("--budget-min", type=float, default=60.0, help="stop training after this many minutes")
    train.add_argument("--seed", type=int, default=0)
    train.add_argument(
        "--renumber",
        type=float,
        default=0.0,
        help="share of the episodes whose object slots are numbered at random, not by mention",
    )
    train.add_argument("--renumber-ground", type=float, default=0.0, help="the same for the grounding examples")
    train.add_argument(
        "--from-adapter",
        type=Path,
        help="go on training this adapter (same --layers; its own rank and LoRA layers) instead of a new one",
    )
    train.add_argument("--dry-run", action="store_true", help="train but write nothing (to time the steps)")
    train.set_defaults(func=train_command)

    evaluate = commands.add_parser("eval", help="agreement with the expert, grounding accuracy, latency")
    evaluate.add_argument("--split", choices=["val", "test"], default="val")
    evaluate.add_argument("--data", type=Path, default=DEFAULT_DIR)
    evaluate.add_argument("--adapter", type=Path, help="adapter folder (default: the committed one)")
    evaluate.add_argument(
        "--ground-adapter",
        help="grounding adapter: a folder, 'none' (the planning adapter grounds) or 'auto' (default: the "
        "committed one beside the committed planning adapter, if any)",
        default="auto",
    )
    evaluate.add_argument("--limit-states", type=int, default=0, help="evaluate the first N states (0: all)")
    evaluate.add_argument("--limit-grounding", type=int, default=0, help="evaluate the first N instructions (0: all)")
    evaluate.add_argument("--json", action="store_true", help="print the metrics as JSON")
    evaluate.set_defaults(func=eval_command)

    export = commands.add_parser("export", help="the base model with the adapter merged in, for a server to serve")
    export.add_argument("--out", type=Path, required=True, help="the folder to write (config, weights, tokenizer)")
    export.set_defaults(func=export_command)


def _one_thread() -> None:
    os.environ.setdefault("OMP_NUM_THREADS", "1")


def dataset_command(args: argparse.Namespace) -> int:
    from services.planner.learned.dataset import build

    manifest = build(args.out)
    for name, info in manifest["files"].items():
        print(f"{name}: {info['rows']} rows  sha256 {info['sha256'][:16]}")
    print(f"dataset sha256 {manifest['sha256']} -> {args.out}")
    return 0


def train_command(args: argparse.Namespace) -> int:
    _one_thread()
    from services.planner.learned.train import train

    record = train(args)
    print(json.dumps(record, indent=2))
    return 0


def eval_command(args: argparse.Namespace) -> int:
    _one_thread()
    from services.planner.learned.evaluate import evaluate, summary

    metrics = evaluate(args)
    print(json.dumps(metrics, indent=2) if args.json else summary(metrics))
    return 0


def export_command(args: argparse.Namespace) -> int:
    _one_thread()
    from services.planner.learned.export import export_merged

    print(json.dumps(export_merged(args.out), indent=2))
    return 0
