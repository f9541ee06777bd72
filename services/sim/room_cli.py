"""The room tasks' part of ``doremi sim demo``: their arguments and params.

``services.sim.cli`` adds these arguments to its ``demo`` command, so
``doremi sim demo --task {obstacle_avoidance,move_box,prepare_food} --seed S [...] --json`` runs
the room expert (with ground-truth monitoring) through the sim's HTTP API.
"""

import argparse
from typing import Any

ROOM_TASKS = ("obstacle_avoidance", "move_box", "prepare_food")


def add_room_arguments(demo: argparse.ArgumentParser) -> None:
    room = demo.add_argument_group("room tasks (obstacle_avoidance, move_box, prepare_food)")
    room.add_argument("--box", help="move_box: the box colour (red, yellow, orange, green, blue, purple)")
    room.add_argument("--foods", help="prepare_food: foods for the plate, comma separated (2-5)")
    room.add_argument(
        "--finish-distance-m", type=float, help="obstacle_avoidance: distance of the finish line (8-16 m)"
    )
    room.add_argument(
        "--obstacle-density", type=float, default=0.0, help="obstacle_avoidance: density d of appearing obstacles"
    )
    room.add_argument(
        "--no-monitor",
        action="store_true",
        help="run every skill to its end instead of aborting on a violated constraint (open loop)",
    )


def room_params(args: argparse.Namespace) -> dict[str, Any]:
    """TaskParams fields the room arguments set."""
    params: dict[str, Any] = {}
    if args.box:
        params["box"] = args.box.strip()
    if args.foods:
        params["foods"] = [f.strip() for f in args.foods.split(",") if f.strip()]
    if args.finish_distance_m is not None:
        params["finish_distance_m"] = args.finish_distance_m
    return params
