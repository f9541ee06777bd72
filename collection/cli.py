"""``doremi dataset collect``, and collecting the split ``doremi detector eval`` finds missing.

Registered into the top-level CLI by ``register``. The detector's CLI must not import the sim,
so it asks for a missing split through the collector this module hands it
(``services.detector.cli.set_split_collector``). Heavy imports (mujoco, cv2) happen inside the
handlers, so ``doremi --help`` stays fast.
"""

import argparse
import json
import logging
from dataclasses import replace
from pathlib import Path

from services.detector import cli as detector_cli
from services.detector.dataset.format import SPLITS

DEFAULT_DATA = detector_cli.DEFAULT_DATA


def register(subparsers: argparse._SubParsersAction) -> None:
    dataset = subparsers.add_parser("dataset", help="labelled detector datasets from the sim")
    dataset_sub = dataset.add_subparsers(dest="dataset_command", metavar="COMMAND", required=True)
    collect = dataset_sub.add_parser(
        "collect", help="labelled frames from scripted sim episodes with disturbances (B.4)"
    )
    collect.add_argument("--out", type=Path, default=DEFAULT_DATA, help="dataset folder (default: %(default)s)")
    collect.add_argument("--scene", default="tabletop", help="scene to collect in (default: %(default)s)")
    collect.add_argument("--splits", default=",".join(SPLITS), help="comma-separated splits (default: %(default)s)")
    collect.add_argument(
        "--episodes",
        default="",
        metavar="SPLIT=N,...",
        help="episodes per split, e.g. train=80,test=24 (default: train=480,val=24,test=24,unseen=24)",
    )
    collect.add_argument("--questions-per-frame", type=int, default=6)
    collect.add_argument(
        "--time-limit", type=float, default=None, help="seconds of sim time per episode (default: the scene's)"
    )
    collect.add_argument("--seed", type=int, default=0, help="offsets every split's seeds")
    collect.add_argument(
        "--camera",
        default=None,
        help="camera of the frames, or several joined by '+' side by side, e.g. front+wrist (default: the scene's)",
    )
    collect.add_argument(
        "--label-every",
        type=int,
        default=1,
        metavar="K",
        help="label every K-th frame of 0.2 s (default: every one; the committed room splits: 5, one a second)",
    )
    collect.add_argument(
        "--questions",
        choices=("scene", "answerable", "all"),
        default="scene",
        help="which questions get labels: only those the frame can answer (what is asked about is in view), "
        "all of them, or the scene's choice (room: answerable, tabletop: all) (default: %(default)s)",
    )
    collect.add_argument(
        "--tasks",
        metavar="NAMES",
        help="comma-separated task families to collect, in turn (default: all of the scene's, e.g. room: "
        "obstacle_avoidance,move_box,prepare_food)",
    )
    collect.add_argument(
        "--placing-only",
        action="store_true",
        help="label only the frames of a running put or place (an object held low over its target, the "
        "instants after its release): hard cases to add to a training collection",
    )
    collect.set_defaults(func=_collect)
    detector_cli.set_split_collector(collect_missing_splits)


def _episodes(text: str) -> dict[str, int]:
    from collection.detector_frames import DEFAULT_EPISODES

    episodes = dict(DEFAULT_EPISODES)
    for part in filter(None, (p.strip() for p in text.split(","))):
        split, _, n = part.partition("=")
        if split not in SPLITS or not n.isdigit():
            raise SystemExit(f"--episodes: expected SPLIT=N with SPLIT in {', '.join(SPLITS)}, got {part!r}")
        episodes[split] = int(n)
    return episodes


def _collect(args: argparse.Namespace) -> int:
    from collection.detector_frames import CollectConfig, collect

    logging.getLogger("doremi.detector").setLevel(logging.INFO)
    splits = tuple(s.strip() for s in args.splits.split(",") if s.strip())
    config = CollectConfig(
        scene=args.scene,
        episodes=_episodes(args.episodes),
        questions_per_frame=args.questions_per_frame,
        seed=args.seed,
        time_limit_s=args.time_limit,
        camera=args.camera,
        label_every=args.label_every,
        answerable_only={"scene": None, "answerable": True, "all": False}[args.questions],
        tasks=tuple(t.strip() for t in args.tasks.split(",") if t.strip()) if args.tasks is not None else None,
        placing_only=args.placing_only,
    )
    try:
        meta = collect(args.out, config, splits)
    except ValueError as exc:
        raise SystemExit(f"doremi dataset collect: {exc}") from None
    print(json.dumps(meta["splits"], indent=2))
    return 0


def collect_missing_splits(root: Path, on_disk: dict, splits: tuple[str, ...], episodes: int | None) -> None:
    """Collect ``splits`` into ``root`` like the ones there (``on_disk``: their meta.json config: the same
    scene, camera and frame size); ``episodes`` per split, else the collect defaults."""
    from collection.detector_frames import CollectConfig, collect

    kept = ("scene", "camera", "frame_size", "label_every", "answerable_only")
    config = CollectConfig(**{k: on_disk[k] for k in kept if k in on_disk})
    if episodes is not None:
        config = replace(config, episodes={**config.episodes, **{s: episodes for s in splits}})
    collect(root, config, splits)
