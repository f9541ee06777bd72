"""``doremi sim ...``: the sim's commands, registered into the top-level CLI by ``register``."""

import argparse
import asyncio
import json
import os
from pathlib import Path

from schemas.tasks import Disturbances, TaskParams, TaskSpec
from services.sim.room_cli import ROOM_TASKS, add_room_arguments, room_params

SIM_URL_ENV = "DOREMI_SIM_URL"


def register(subparsers: argparse._SubParsersAction) -> None:
    sim = subparsers.add_parser("sim", help="MuJoCo sim service: demo episodes and serving")
    commands = sim.add_subparsers(dest="sim_command", required=True)

    demo = commands.add_parser("demo", help="run the scripted expert through the sim's HTTP API")
    demo.add_argument("--task", choices=["pick_place", "stack_in_order", *ROOM_TASKS], default="stack_in_order")
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--drop-p", type=float, default=0.0, help="held block drop rate per second")
    demo.add_argument("--place-noise-cm", type=float, default=0.0, help="place offset radius, uniform in [0, n] cm")
    demo.add_argument("--pick-failure-p", type=float, default=0.0, help="probability that a pick fails")
    demo.add_argument("--blocks", help="block colours, comma separated (stack: bottom first; pick_place: one)")
    demo.add_argument("--unseen", action="store_true", help="random table and background colours")
    demo.add_argument("--instruction", help="natural-language instruction instead of --blocks")
    demo.add_argument(
        "--sim-url",
        default=os.environ.get(SIM_URL_ENV),
        help=f"sim service URL (env {SIM_URL_ENV}); in process when unset",
    )
    demo.add_argument("--frame-size", type=int, default=224)
    demo.add_argument(
        "--time-limit", type=float, help="episode limit in sim seconds (default: the scene's, as the sim publishes it)"
    )
    demo.add_argument("--snapshot-at", type=float, help="save every camera's frame (PNG) at this sim time")
    demo.add_argument("--snapshot-dir", type=Path, default=Path("."))
    demo.add_argument("--json", action="store_true", help="print the result as JSON")
    add_room_arguments(demo)
    demo.set_defaults(func=demo_command)

    serve = commands.add_parser("serve", help="serve the sim service with uvicorn (settings from SIM_* env)")
    serve.set_defaults(func=serve_command)


def spec_from_args(args: argparse.Namespace) -> TaskSpec:
    params: dict = {"unseen": args.unseen}
    if args.blocks:
        colors = [c.strip() for c in args.blocks.split(",") if c.strip()]
        if args.task == "pick_place":
            params["block"] = colors[0]
        else:
            params["blocks"] = colors
    params.update(room_params(args))
    return TaskSpec(
        task=args.task,
        instruction=args.instruction,
        params=TaskParams(**params),
        seed=args.seed,
        disturbances=Disturbances(
            drop_p=args.drop_p,
            place_noise_cm=args.place_noise_cm,
            pick_failure_p=args.pick_failure_p,
            obstacle_density=args.obstacle_density,
        ),
    )


def demo_command(args: argparse.Namespace) -> int:
    from services.sim.demo import run_demo

    try:
        result = asyncio.run(
            run_demo(
                spec_from_args(args),
                args.sim_url,
                frame_size=args.frame_size,
                time_limit_s=args.time_limit,
                monitor=not args.no_monitor,
                snapshot_at_s=args.snapshot_at,
                snapshot_dir=args.snapshot_dir,
            )
        )
    except (ValueError, RuntimeError) as exc:
        print(f"doremi sim demo: {exc}")
        return 2
    result.pop("frame_ms")
    result.pop("step_ms")
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(
            f"{result['instruction']} (seed {result['seed']}): success={result['success']} "
            f"sim {result['sim_time_s']:.2f} s, wall {result['wall_time_s']:.2f} s, "
            f"{result['realtime_factor']}x real time, {len(result['events'])} events"
        )
    return 0 if result["success"] else 1


def serve_command(args: argparse.Namespace) -> int:
    from services.common.serve import main as serve

    return serve(["services.sim.main:app_factory"])
