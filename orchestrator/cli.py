"""``doremi run``: one episode, printing a readable transcript or the result as JSON.

The services are the URLs given (flags or ``ORCH_PLANNER_URL`` / ``ORCH_DETECTOR_URL`` /
``ORCH_SIM_URL``); a service without a URL is started in this process.
"""

import argparse
import os
import sys

from schemas.orchestrator import ClockName, DetectorMode, PolicyName
from schemas.tasks import SCENE_OF_TASK
from services.planner.cli import add_openai_arguments, planner_overrides

POLICIES = list(PolicyName.__args__)
CLOCKS = list(ClockName.__args__)
DETECTORS = list(DetectorMode.__args__)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("run", help="run one episode (DoReMi or a baseline) and print its transcript or result")
    add_task_arguments(p)
    p.add_argument("--clock", default="fast", choices=CLOCKS, help="'realtime' paces the sim at wall-clock speed")
    s = p.add_argument_group("services")
    for name in ("planner", "detector", "sim"):
        env = f"ORCH_{name.upper()}_URL"
        s.add_argument(
            f"--{name}-url", default=os.environ.get(env), help=f"{name} URL (env {env}); in process when unset"
        )
    add_backend_arguments(s)
    add_openai_arguments(s)
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of the transcript")
    p.add_argument(
        "--video", metavar="PATH", help="write the episode's film (.mp4 or .gif): frames bordered green/red by verdict"
    )
    p.set_defaults(func=run_command)


def add_task_arguments(p: argparse.ArgumentParser) -> None:
    """The flags of one episode, shared by ``doremi run`` and ``doremi video`` (one vocabulary)."""
    p.add_argument("--task", required=True, choices=sorted(SCENE_OF_TASK), help="task family")
    p.add_argument("--instruction", help="natural-language instruction (generated from the task params when left out)")
    p.add_argument("--policy", default="doremi", choices=POLICIES, help="DoReMi or a baseline")
    p.add_argument("--seed", type=int, default=0, help="scene and disturbance seed")
    p.add_argument("--blocks", help="stack_in_order: block colours bottom first, e.g. blue,red,green")
    p.add_argument("--block", help="pick_place: the block colour")
    g = p.add_argument_group("disturbances (paper 5.1, 5.2.1)")
    g.add_argument("--drop-p", type=float, default=0.0, help="rate (1/s) at which a held object drops")
    g.add_argument("--place-noise-cm", type=float, default=0.0, help="place offset radius uniform in [0, n] cm")
    g.add_argument("--pick-failure-p", type=float, default=0.0, help="probability that a pick fails")
    g.add_argument("--obstacle-density", type=float, default=0.0, help="room: density of obstacles that appear")
    m = p.add_argument_group("monitoring and time")
    m.add_argument(
        "--detector-mode",
        default="service",
        choices=DETECTORS,
        help="'service': the detector service answers; 'oracle': the sim's ground truth (the upper bound)",
    )
    m.add_argument("--period", type=float, default=0.2, help="detector period Δt in sim seconds (4.3)")
    m.add_argument("--ensemble", type=int, default=2, help="consecutive 'no' answers that make a violation (C.1)")
    m.add_argument("--replan-period", type=float, default=3.0, help="periodic policy: re-plan interval (s)")
    m.add_argument("--time-limit", type=float, help="episode limit in sim seconds (default: 20 tabletop, 90 room)")


def add_backend_arguments(group) -> None:
    group.add_argument("--planner-backend", help="backend of an in-process planner (default: PLANNER_BACKEND or hf)")
    group.add_argument(
        "--detector-backend", help="backend of an in-process detector (default: DETECTOR_BACKEND or compact)"
    )


def build_task(args: argparse.Namespace, *, clock: str | None = None, command: str = "doremi run"):
    """The TaskCreate the flags of :func:`add_task_arguments` describe; a bad one exits naming its field."""
    from pydantic import ValidationError

    from schemas.orchestrator import TaskCreate

    params = {}
    if args.blocks:
        params["blocks"] = [b.strip() for b in args.blocks.split(",") if b.strip()]
    if args.block:
        params["block"] = args.block
    fields = {
        "task": args.task,
        "instruction": args.instruction,
        "seed": args.seed,
        "params": params,
        "disturbances": {
            "drop_p": args.drop_p,
            "place_noise_cm": args.place_noise_cm,
            "pick_failure_p": args.pick_failure_p,
            "obstacle_density": args.obstacle_density,
        },
        "policy": args.policy,
        "clock": clock or args.clock,
        "detector": args.detector_mode,
        "detector_period_s": args.period,
        "ensemble_k": args.ensemble,
        "replan_period_s": args.replan_period,
        "time_limit_s": args.time_limit,
    }
    try:
        return TaskCreate.model_validate({k: v for k, v in fields.items() if v is not None})
    except ValidationError as exc:
        reasons = "; ".join(f"{'.'.join(str(x) for x in e['loc']) or 'task'}: {e['msg']}" for e in exc.errors())
        raise SystemExit(f"{command}: invalid task: {reasons}") from None


def run_command(args: argparse.Namespace) -> int:
    import asyncio

    os.environ.setdefault("MUJOCO_GL", "osmesa")
    task = build_task(args)
    if args.video:
        from orchestrator.films.render import video_format

        try:
            video_format(args.video)  # a bad suffix fails before the episode runs
        except ValueError as exc:
            raise SystemExit(f"doremi run: --video: {exc}") from None
    from orchestrator.grounding import InstructionRefused

    try:
        result = asyncio.run(_run(task, args))
    except InstructionRefused as exc:
        print(f"doremi run: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:
        print(f"doremi run: {exc}", file=sys.stderr)
        if "detector" in str(exc).lower() and task.detector == "service":
            print(
                "doremi run: no usable detector; --detector-mode oracle runs with ground-truth answers", file=sys.stderr
            )
        return 2
    if args.json:
        print(result.model_dump_json(indent=2))
    else:
        print(_summary(result))
    return 0 if result.success else 1


async def _run(task, args):
    from orchestrator.clock import make_clock
    from orchestrator.config import OrchestratorSettings
    from orchestrator.engine import Episode
    from orchestrator.grounding import ground_task, grounded_task
    from orchestrator.policies import make_policy
    from orchestrator.stack import needed_services, open_stack
    from orchestrator.transcript import Transcript

    settings = OrchestratorSettings(db_path=":memory:")
    urls = {"planner": args.planner_url, "detector": args.detector_url, "sim": args.sim_url}
    async with open_stack(
        settings,
        urls=urls,
        include=needed_services(task.detector),
        planner_backend=args.planner_backend,
        detector_backend=args.detector_backend,
        planner_settings=planner_overrides(args, None),
    ) as services:
        task = grounded_task(task, await ground_task(task, services.planner))  # refused before any session
        emit = None if args.json else Transcript(sys.stdout)
        film = None
        if args.video:
            from orchestrator.films import EpisodeFilm

            film = EpisodeFilm(services, task, settings)
            services, emit = film.services, film.chain(emit)
        episode = Episode(
            task,
            services,
            make_clock(task.clock, rate=settings.realtime_rate),
            settings,
            policy=make_policy(task),
            emit=emit,
        )
        result = await episode.run()
        if film is not None:
            written = await film.write(args.video)
            print(f"video: {written}" if written else "video: none (no frame was taken)", file=sys.stderr)
        return result


def _summary(result) -> str:
    c = result.detector_confusion
    lines = [
        f"success: {result.success}   sim time: {result.exec_time_s:.2f} s   wall: {result.wall_time_s:.2f} s   "
        f"plans: {result.n_plans}",
        f"violations: {len(result.violations)}   "
        f"detection times (s): {', '.join(f'{t:.2f}' for t in result.detection_times_s) or '-'}"
        f"   abort latencies (ms): {', '.join(f'{t * 1000:.1f}' for t in result.abort_latencies_s) or '-'}",
        f"detector: tp={c.tp} tn={c.tn} fp={c.fp} fn={c.fn}   missed ticks: {result.missed_ticks}",
    ]
    return "\n".join(lines)
