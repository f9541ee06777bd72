"""``doremi detector {train,calibrate,finetune-blip2,eval}``.

Heavy imports (torch, transformers) happen inside the handlers, so ``doremi --help`` stays fast.
Datasets come from ``doremi dataset collect`` (``collection/cli.py``): collecting needs the sim,
which the detector does not import, so ``eval`` collects a missing split through the collector
that package registers (:func:`set_split_collector`).
"""

import argparse
import json
import logging
import sys
from collections.abc import Callable
from pathlib import Path

from services.detector.dataset.checksums import COMMITTED_SPLITS
from services.detector.dataset.format import SPLITS

DEFAULT_DATA = Path("data/detector")
EVAL_DATA = COMMITTED_SPLITS / "tabletop"  # committed, checksummed (dataset/checksums.py)
TABLETOP_CROP = "0.14,0.06,0.80,0.90"
DEFAULT_CHANNELS = {"object": (24, 48, 48), "relation": (24, 48, 48), "film": (16, 32, 48)}
COMPACT_RECIPE = (
    "doremi dataset collect --out data/detector && "
    "doremi detector train --data data/detector --out services/detector/weights"
)

# (dataset root, its meta.json config, the missing splits, episodes per split or None) → collected on disk
SplitCollector = Callable[[Path, dict, tuple[str, ...], int | None], None]
_split_collector: SplitCollector | None = None


def set_split_collector(collector: SplitCollector) -> None:
    """How ``eval`` collects a split that is not on disk yet (registered by ``collection.cli``)."""
    global _split_collector
    _split_collector = collector


def register(subparsers: argparse._SubParsersAction) -> None:
    detector = subparsers.add_parser("detector", help="train, fine-tune and evaluate the constraint detector")
    det_sub = detector.add_subparsers(dest="detector_command", metavar="COMMAND", required=True)

    train = det_sub.add_parser("train", help="train the compact detector on a dataset")
    train.add_argument("--data", type=Path, default=DEFAULT_DATA)
    train.add_argument("--out", type=Path, default=Path("services/detector/weights"))
    train.add_argument("--epochs", type=int, default=6)
    train.add_argument("--image-size", type=int, default=128)
    train.add_argument(
        "--crop",
        default=TABLETOP_CROP,
        metavar="TOP,LEFT,BOTTOM,RIGHT",
        help="region of interest as fractions of the frame (default: %(default)s, the tabletop workspace "
        "in the front camera; 0,0,1,1 for the whole frame)",
    )
    train.add_argument(
        "--architecture",
        choices=["film", "object", "relation"],
        default="object",
        help="object: ObjectNet, grounded on the question's colour words (compact/object_net.py); relation: "
        "RelationNet, ObjectNet colour-blind but for those masks (compact/relation_net.py); film: CompactNet",
    )
    train.add_argument(
        "--channels",
        default=None,
        metavar="C0,C1,C2",
        help="backbone channels (default: "
        + "; ".join(f"{k} {','.join(map(str, v))}" for k, v in DEFAULT_CHANNELS.items())
        + ")",
    )
    train.add_argument(
        "--object-words",
        action="store_true",
        help="ObjectNet: ground object words by the colour a person names for them ('apple' → red; "
        "compact/grounding.py OBJECT_COLOURS), as the room's foods are named; default: colour words only",
    )
    train.add_argument(
        "--name", default="doremi-compact", help="the model's name, as /readyz and every answer report it"
    )
    train.add_argument("--lr", type=float, default=2e-3)
    train.add_argument(
        "--init",
        type=Path,
        default=None,
        help="continue training a saved compact model (its architecture and input settings win)",
    )
    train.add_argument(
        "--colour-table",
        choices=["css", "xkcd"],
        default="css",
        help="the values of the colour words (compact/grounding.py): CSS named colours, or the xkcd colour survey's",
    )
    train.add_argument(
        "--colour-masks",
        choices=["similarity", "naming"],
        default="similarity",
        help="how a colour word's mask reads a pixel (compact/config.py colour_masks): its closeness to the "
        "word's colour, or the share of it the word names against the colour table's other colours",
    )
    train.add_argument(
        "--warm-start",
        type=Path,
        default=None,
        metavar="OBJECTNET",
        help="with --architecture relation: start from a saved ObjectNet's weights where they fit "
        "(its input settings win; compact/relation_net.py warm_start)",
    )
    train.add_argument(
        "--more-data",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="a further dataset folder whose train split is added to --data's (repeatable; validation "
        "stays --data's), e.g. one `doremi dataset collect --tasks move_box` folder",
    )
    train.add_argument(
        "--more-val",
        type=Path,
        action="append",
        default=[],
        metavar="DIR",
        help="a further dataset folder whose val split joins --data's in choosing the epoch (repeatable; the "
        "operating point is still chosen on --data's val), e.g. one `doremi dataset collect --placing-only` folder",
    )
    train.add_argument(
        "--questions-per-step", type=int, default=6, help="of each frame's questions, this many per step"
    )
    train.add_argument("--threads", type=int, default=2)
    train.add_argument("--seed", type=int, default=0)
    train.set_defaults(func=_train)

    cal = det_sub.add_parser(
        "calibrate", help="choose compact weights' operating point on a validation split and save it with them"
    )
    cal.add_argument(
        "--model",
        type=Path,
        default=Path("services/detector/weights"),
        help="compact weights folder (default: %(default)s)",
    )
    cal.add_argument(
        "--data",
        type=Path,
        default=EVAL_DATA,
        help="dataset folder (default: the committed splits, services/detector/splits/tabletop)",
    )
    cal.add_argument("--split", choices=[s for s in SPLITS if s != "test"], default="val")
    cal.add_argument("--target-tpr", type=float, default=None, help="default: 0.98 (operating_point.py)")
    cal.add_argument("--target-tnr", type=float, default=None, help="default: 0.95")
    cal.add_argument("--threads", type=int, default=2)
    cal.set_defaults(func=_calibrate)

    ft = det_sub.add_parser(
        "finetune-blip2", help="LoRA fine-tune a blip-family detector (paper: 128 pairs from 5 demos)"
    )
    ft.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ft.add_argument("--backend", choices=["blip2", "instructblip", "blip"], default="blip2")
    ft.add_argument("--model", default=None, help="hub id or local path (default: the backend's default)")
    ft.add_argument("--out", type=Path, default=Path("runs/blip2-lora"))
    ft.add_argument("--demos", type=int, default=5)
    ft.add_argument("--pairs", type=int, default=128)
    ft.add_argument("--epochs", type=int, default=5)
    ft.add_argument("--lr", type=float, default=1e-4)
    ft.add_argument("--rank", type=int, default=8)
    ft.add_argument("--batch-size", type=int, default=8)
    ft.add_argument("--device", default="cpu")
    ft.add_argument("--dtype", default="auto", choices=["auto", "float32", "float16", "bfloat16"])
    ft.add_argument("--seed", type=int, default=0)
    ft.set_defaults(func=_finetune)

    ev = det_sub.add_parser("eval", help="TP/TN/FP/FN, TPR/TNR/PPV/NPV (C.3) per split and task family")
    ev.add_argument(
        "--split",
        choices=list(SPLITS),
        action="append",
        dest="splits",
        help="split to score; repeat for several (default: test)",
    )
    ev.add_argument(
        "--scene",
        choices=["tabletop", "room"],
        default="tabletop",
        help="whose committed splits and weights are the defaults of --data and --model (default: %(default)s)",
    )
    ev.add_argument(
        "--data",
        type=Path,
        default=None,
        help="dataset folder (default: the scene's committed val, test and unseen splits, "
        "services/detector/splits/<scene>, verified by their checksums; a split missing from another folder "
        "is collected there first)",
    )
    ev.add_argument("--backend", default="compact")
    ev.add_argument("--model", default=None, help="default: the scene's committed weights (compact)")
    ev.add_argument(
        "--allow-untrained-scene",
        action="store_true",
        help="score weights trained on another scene than the data's (as DETECTOR_ALLOW_UNTRAINED_SCENE=true "
        "answers such frames); refused otherwise",
    )
    ev.add_argument("--lora-adapter", type=Path, default=None)
    ev.add_argument("--device", default="cpu")
    ev.add_argument("--dtype", default="auto")
    ev.add_argument(
        "--violation-confidence",
        type=float,
        default=None,
        metavar="C",
        help="report a constraint violated when P(violated) >= C (default: the model's operating point, else 0.5)",
    )
    ev.add_argument("--threads", type=int, default=1)
    ev.add_argument(
        "--collect-episodes",
        type=int,
        default=None,
        metavar="N",
        help="episodes per missing split when one has to be collected first (default: the collect defaults)",
    )
    ev.add_argument("--json", action="store_true", help="print the report as JSON")
    ev.set_defaults(func=_eval)


def _train(args: argparse.Namespace) -> int:
    from schemas.sim import view_cameras
    from services.detector.compact.config import GROUNDED_ARCHITECTURES, CompactConfig
    from services.detector.compact.grounding import OBJECT_COLOURS
    from services.detector.training.calibrate import calibrate
    from services.detector.training.train_compact import TrainRecipe, train

    logging.getLogger("doremi.detector").setLevel(logging.INFO)
    command = (
        " ".join(["doremi", "detector", "train", *sys.argv[3:]])
        if sys.argv[1:3] == ["detector", "train"]
        else COMPACT_RECIPE
    )
    crop = tuple(float(v) for v in args.crop.split(","))
    if args.object_words and args.architecture not in GROUNDED_ARCHITECTURES:
        raise SystemExit(
            "--object-words grounds the masks of ObjectNet and RelationNet: use --architecture object or relation"
        )
    if len(crop) != 4 or not (0 <= crop[0] < crop[2] <= 1 and 0 <= crop[1] < crop[3] <= 1):
        raise SystemExit(
            f"--crop: expected TOP,LEFT,BOTTOM,RIGHT fractions with top < bottom and left < right, got {args.crop!r}"
        )
    channels = tuple(int(c) for c in args.channels.split(",")) if args.channels else DEFAULT_CHANNELS[args.architecture]
    data = _data_meta(args.data)
    for flag, split, folders in (("--more-data", "train", args.more_data), ("--more-val", "val", args.more_val)):
        for folder in folders:
            theirs, ours = _data_meta(folder).get("config", {}), data.get("config", {})
            if not (folder / f"{split}.jsonl").is_file():
                raise SystemExit(f"{flag}: no {split} split in {folder}")
            differ = [k for k in ("scene", "camera", "frame_size") if theirs.get(k) != ours.get(k)]
            if differ:
                raise SystemExit(f"{flag}: {folder} differs from {args.data} in {', '.join(differ)}")
    views = len(view_cameras(data.get("config", {}).get("camera") or "front"))  # frames of 'front+wrist': 2 views
    config = CompactConfig(
        image_size=args.image_size,
        crop=crop,
        architecture=args.architecture,
        stem_channels=channels,
        views=views,
        object_colours=dict(OBJECT_COLOURS) if args.object_words else {},
        colour_table=args.colour_table,
        colour_masks=args.colour_masks,
        training={
            "name": args.name,
            "command": command,
            "data": data,
            **({"more_data": {str(d): _data_meta(d) for d in args.more_data}} if args.more_data else {}),
            **({"more_val": {str(d): _data_meta(d) for d in args.more_val}} if args.more_val else {}),
        },
    )
    record = train(
        args.data,
        args.out,
        config,
        TrainRecipe(
            epochs=args.epochs,
            lr=args.lr,
            questions_per_step=args.questions_per_step,
            threads=args.threads,
            seed=args.seed,
        ),
        init=args.init,
        warm_start=args.warm_start,
        more_data=args.more_data,
        more_val=args.more_val,
    )
    try:
        record["operating_point"] = calibrate(args.out, args.data)  # on --data's val (not --more-val's)
    except ValueError as exc:  # e.g. a val split without a single violated constraint
        logging.getLogger("doremi.detector").warning("weights saved uncalibrated (the service will use 0.5): %s", exc)
        record["operating_point"] = None
    print(json.dumps({k: v for k, v in record.items() if k != "history"}, indent=2))
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    from services.common.threads import limit_threads
    from services.detector.operating_point import TARGET_TNR, TARGET_TPR
    from services.detector.training.calibrate import calibrate

    limit_threads(args.threads)
    point = _verified(
        calibrate,
        args.model,
        args.data,
        args.split,
        target_tpr=TARGET_TPR if args.target_tpr is None else args.target_tpr,
        target_tnr=TARGET_TNR if args.target_tnr is None else args.target_tnr,
    )
    print(json.dumps(point, indent=2))
    return 0


def _data_meta(root: Path) -> dict:
    meta = root / "meta.json"
    return json.loads(meta.read_text()) if meta.is_file() else {}


def _finetune(args: argparse.Namespace) -> int:
    from services.detector.config import DetectorSettings
    from services.detector.dataset.format import load_frames, read_split
    from services.detector.registry import REGISTRY
    from services.detector.training.finetune_blip2 import LabelledQuestion, LoraRecipe, finetune, select_demo_pairs

    logging.getLogger("doremi.detector").setLevel(logging.INFO)
    rows = select_demo_pairs(read_split(args.data, "train"), demos=args.demos, pairs=args.pairs, seed=args.seed)
    frames = load_frames(args.data, rows)
    samples = [LabelledQuestion(frames[r.frame], r.question, r.answer_yes) for r in rows]
    settings = DetectorSettings(backend=args.backend, model=args.model, device=args.device, dtype=args.dtype)
    backend = REGISTRY.resolve(args.backend)(settings)
    recipe = LoraRecipe(
        rank=args.rank, alpha=2 * args.rank, lr=args.lr, epochs=args.epochs, batch_size=args.batch_size, seed=args.seed
    )
    out = finetune(backend, samples, args.out, recipe)
    print(
        json.dumps(
            {
                "adapter": str(out),
                "pairs": len(samples),
                "demos": len({r.episode for r in rows}),
                "serve_with": f"DETECTOR_BACKEND={args.backend} DETECTOR_LORA_ADAPTER={out}",
            },
            indent=2,
        )
    )
    return 0


def _eval(args: argparse.Namespace) -> int:
    from services.common.threads import limit_threads
    from services.detector.config import DEFAULT_SCENE_WEIGHTS, DetectorSettings
    from services.detector.dataset.checksums import verify_split
    from services.detector.dataset.format import has_split
    from services.detector.registry import REGISTRY
    from services.detector.training.evaluate import evaluate

    limit_threads(args.threads)
    if args.data is None:
        args.data = COMMITTED_SPLITS / args.scene
    if args.model is None and args.backend == "compact":
        args.model = DEFAULT_SCENE_WEIGHTS.get(args.scene)  # None: the default (tabletop) weights
    splits = list(dict.fromkeys(args.splits or ["test"]))
    missing = [s for s in splits if not has_split(args.data, s)]
    if missing and args.data.resolve().is_relative_to(COMMITTED_SPLITS):  # the committed splits are never added to
        raise SystemExit(
            f"split(s) {', '.join(missing)} are not among the committed splits in {args.data}: "
            "collect them into a folder of your own (doremi dataset collect --out DIR) and pass --data DIR"
        )
    if missing:  # a split that is not on disk yet is collected first
        if _split_collector is None:
            raise SystemExit(f"split(s) {', '.join(missing)} missing in {args.data}: run doremi dataset collect")
        print(f"collecting missing split(s) {', '.join(missing)} into {args.data}", file=sys.stderr)
        on_disk = _data_meta(args.data).get("config", {})  # the same scene and camera as the splits there
        _split_collector(args.data, on_disk, tuple(missing), args.collect_episodes)
    for split in splits:  # before any model is loaded: a split that differs is refused at once
        _verified(verify_split, args.data, split)
    settings = DetectorSettings(
        backend=args.backend,
        model=args.model,
        lora_adapter=args.lora_adapter,
        device=args.device,
        dtype=args.dtype,
        violation_confidence=args.violation_confidence,
        threads=args.threads,
    )
    backend = REGISTRY.resolve(args.backend)(settings)
    data_scene = _data_meta(args.data).get("config", {}).get("scene")
    if backend.trained_scene and data_scene and backend.trained_scene != data_scene and not args.allow_untrained_scene:
        raise SystemExit(
            f"{backend.model_id} was trained on {backend.trained_scene} frames, the data in {args.data} are "
            f"{data_scene} frames: pass --allow-untrained-scene to score it there anyway"
        )
    reports = [
        _verified(evaluate, backend, args.data, split, violation_confidence=args.violation_confidence)
        for split in splits
    ]
    if args.json:
        print(json.dumps(reports if len(reports) > 1 else reports[0], indent=2))
    else:
        for report in reports:
            print(format_report(report))
    return 0


def _verified(score, *args, **kwargs):
    """``score(*args, **kwargs)``, a split that differs from its recorded checksums turned into a clear exit."""
    from services.detector.dataset.checksums import SplitMismatch

    try:
        return score(*args, **kwargs)
    except SplitMismatch as exc:
        raise SystemExit(str(exc)) from None


def format_report(report: dict) -> str:
    """Table 9's layout: one line per task family, then the split overall."""
    head = f"{'':<16}{'TP':>6}{'TN':>6}{'FP':>6}{'FN':>6}{'TPR':>7}{'TNR':>7}{'PPV':>7}{'NPV':>7}"
    lines = [f"split {report['split']} — {report['backend']} ({report['model']}), {report['frames']} frames", head]

    def line(name: str, c: dict) -> str:
        rate = lambda v: f"{v:>7.2f}" if v is not None else f"{'N/A':>7}"  # noqa: E731
        return f"{name:<16}{c['TP']:>6}{c['TN']:>6}{c['FP']:>6}{c['FN']:>6}" + "".join(
            rate(c[k]) for k in ("TPR", "TNR", "PPV", "NPV")
        )

    lines += [line(task, c) for task, c in report["per_task"].items()]
    lines.append(line("all", report))
    return "\n".join(lines)
